"""A slow, literal transcription of the VisDrone toolkit's evaluation (dropObjects.m with a full-image mask and
integral image, breakGts.m, clearMOTMex.cpp's per-frame maps, CLEAR_MOT_HUN.m's MT/PT/ML and FM, IDmeasures.m's
block cost matrix), written independently of mttjdt.eval to cross-check its vectorised, sparse, all-classes-at-once
implementation on random data. Facts from the toolkit; no toolkit code copied."""

import numpy as np
from scipy.optimize import linear_sum_assignment


def mround(x):
    return np.sign(x) * np.floor(np.abs(x) + 0.5)


def drop_objects(det, gt, H, W):
    out = []
    if len(det) == 0:
        return np.zeros((0, 10))
    for fr in range(1, int(det[:, 0].max()) + 1):
        cur = det[(det[:, 0] == fr) & (det[:, 7] != 0) & (det[:, 7] != 11)]
        reg = gt[(gt[:, 0] == fr) & ((gt[:, 7] == 0) | (gt[:, 7] == 11))]
        if len(reg):
            mask = np.zeros((H + 1, W + 1))  # 1-based
            for x, y, w, h in np.maximum(1, mround(reg[:, 2:6])).astype(int):
                mask[y:min(H, y + h) + 1, x:min(W, x + w) + 1] = 1
            mask[0, :] = 0
            mask[:, 0] = 0
            ii = mask.cumsum(0).cumsum(1)
            keep = []
            for i, (x, y, w, h) in enumerate(np.maximum(1, mround(cur[:, 2:6])).astype(int)):
                x, y = max(1, min(W, x)), max(1, min(H, y))
                ye, xe = max(1, min(H, y + h)), min(W, x + w)
                v = ii[y, x] + ii[ye, xe] - ii[y, xe] - ii[ye, x]
                if v / (h * w) < 0.5:
                    keep.append(i)
            cur = cur[keep]
        out.append(cur)
    return np.concatenate(out) if out else np.zeros((0, 10))


def break_gts(gt):
    gt = gt.copy()
    _, ic = np.unique(gt[:, 1], return_inverse=True)
    gt[:, 1] = ic + 1
    tracks = np.unique(gt[:, 1])
    nid = tracks.max() + 1
    for t in tracks:
        idx = gt[:, 1] == t
        allcls = np.unique(gt[idx, 7])
        for c in allcls[1:]:
            gt[idx & (gt[:, 7] == c), 1] = nid
            nid += 1
    return gt


def boxiou(a, b):
    ox = max(0.0, min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0]))
    oy = max(0.0, min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1]))
    inter = ox * oy
    return inter / (a[2] * a[3] + b[2] * b[3] - inter)


def clear_mot(g, r, thr=0.5):
    g = g.copy()
    r = r.copy()
    g[:, 1] = np.unique(g[:, 1], return_inverse=True)[1]
    if len(r):
        r[:, 1] = np.unique(r[:, 1], return_inverse=True)[1]
    F = int(max(g[:, 0].max(), r[:, 0].max() if len(r) else 0))
    gtInd = [dict() for _ in range(F)]
    stInd = [dict() for _ in range(F)]
    for i, rr in enumerate(g):
        gtInd[int(rr[0]) - 1][int(rr[1])] = i
    for i, rr in enumerate(r):
        stInd[int(rr[0]) - 1][int(rr[1])] = i
    M = [dict() for _ in range(F)]
    mme = c = fp = miss = 0
    dsum = 0.0
    for t in range(F):
        if t > 0:
            for gid in sorted(M[t - 1]):
                sid = M[t - 1][gid]
                if gid in gtInd[t] and sid in stInd[t]:
                    if 1 - boxiou(g[gtInd[t][gid], 2:6], r[stInd[t][sid], 2:6]) <= thr:
                        M[t][gid] = sid
        ug = sorted(k for k in gtInd[t] if k not in M[t])
        ue = sorted(set(stInd[t]) - set(M[t].values()))
        n = max(len(ug), len(ue))
        INF = 1e9
        cost = np.full((n, n), INF)
        uid = 0
        for i, o in enumerate(ug):
            for j, e in enumerate(ue):
                d = 1 - boxiou(g[gtInd[t][o], 2:6], r[stInd[t][e], 2:6])
                if d <= thr:
                    cost[i, j] = d + 1e-9 * uid
                    uid += 1
        if n:
            a, b = linear_sum_assignment(cost)
            for i, j in zip(a, b):
                if cost[i, j] < INF:
                    M[t][ug[i]] = ue[j]
        if t > 0:
            for ct in M[t]:
                last = next((j for j in range(t - 1, -1, -1) if ct in M[j]), -1)
                if ct in gtInd[t - 1] and last != -1 and M[t][ct] != M[last][ct]:
                    mme += 1
        c += len(M[t])
        for ct, eid in M[t].items():
            dsum += 1 - boxiou(g[gtInd[t][ct], 2:6], r[stInd[t][eid], 2:6])
        fp += len(stInd[t]) - len(M[t])
        miss += len(gtInd[t]) - len(M[t])
    Ngt = int(g[:, 1].max()) + 1
    alltracked = np.zeros((F, Ngt))
    for t in range(F):
        for k, v in M[t].items():
            alltracked[t, k] = v + 1
    Fres = r[:, 0].max() if len(r) else -np.inf
    MT = PT = ML = 0
    FM = 0
    for i in range(Ngt):
        frames = g[g[:, 1] == i, 0].astype(int)
        tl = np.count_nonzero(alltracked[frames - 1, i] > 0)
        ratio = tl / len(frames)
        if ratio < 0.2:
            ML += 1
        elif Fres >= len(frames) and ratio <= 0.8:
            PT += 1
        elif ratio >= 0.8:
            MT += 1
        nz = np.flatnonzero(alltracked[:, i])
        if len(nz):
            b = (alltracked[nz[0]:nz[-1] + 1, i] > 0).astype(int)
            FM += int(np.count_nonzero(np.diff(b) == -1))
    return dict(matches=c, fp=fp, fn=miss, idsw=mme, dist_sum=dsum, gt_tracks=Ngt, mt=MT, pt=PT, ml=ML, fm=FM)


def id_measures(g, r, thr=0.5):
    gids, pids = np.unique(g[:, 1]), np.unique(r[:, 1]) if len(r) else np.zeros(0)
    nG, nP = len(gids), len(pids)
    cost = np.zeros((nG + nP, nG + nP))
    cost[nG:, :nP] = np.inf
    cost[:nG, nP:] = np.inf
    fn = np.zeros_like(cost)
    for i, gi in enumerate(gids):
        gg = g[g[:, 1] == gi]
        for j, pj in enumerate(pids):
            pp = r[r[:, 1] == pj]
            matched = 0
            for row in gg:
                q = pp[pp[:, 0] == row[0]]
                if len(q) and boxiou(row[2:6], q[-1, 2:6]) >= thr:
                    matched += 1
            cost[i, j] = len(gg) + len(pp) - 2 * matched
            fn[i, j] = len(gg) - matched
    for j, pj in enumerate(pids):
        cost[nG + j, j] = np.count_nonzero(r[:, 1] == pj)
    for i, gi in enumerate(gids):
        cost[i, nP + i] = np.count_nonzero(g[:, 1] == gi)
        fn[i, nP + i] = cost[i, nP + i]
    big = cost.copy()
    big[np.isinf(big)] = 1e12
    a, b = linear_sum_assignment(big)
    idfn = sum(fn[i, j] for i, j in zip(a, b))
    return int(len(g) - idfn)


def evaluate(gt_raw, res_raw, W, H, classes):
    gt = drop_objects(gt_raw, gt_raw, H, W)
    res = drop_objects(res_raw, gt_raw, H, W)
    res = res[res[:, 0] <= gt[:, 0].max()] if len(gt) else res[:0]
    gt = break_gts(gt)
    out = {}
    for c in classes:
        g = gt[gt[:, 7] == c]
        if len(g) == 0:
            continue
        r = res[res[:, 7] == c]
        d = clear_mot(g, r)
        d["idtp"] = id_measures(g, r)
        d["num_objects"], d["num_predictions"] = len(g), len(r)
        out[c] = d
    return out
