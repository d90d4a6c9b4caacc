import numpy as np



def row(frame, tid, x, y, w, h, cat=1, score=1.0):
    """One VisDrone line as a list: frame,id,x,y,w,h,score,category,truncation,occlusion."""
    return [frame, tid, x, y, w, h, score, cat, 0, 0]


def rows(*items):
    a = np.asarray([list(r) for r in items], dtype=np.float64)
    return a.reshape(-1, 10)  # (M, 10)





