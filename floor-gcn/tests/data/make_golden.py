#!/usr/bin/env python3
"""Golden vectors for floor-gcn, computed independently of the crate with numpy only.

The encoder follows PyTorch Geometric's GCNConv written as message passing over an edge list
(not as a dense matrix): every ordered pair (source j, target i), i != j, of the complete
graph carries the weight w_ij; gcn_norm adds self-loops of weight 1, takes the degree as the
scatter-sum of weights at the target, and scales each edge by deg^-1/2[j] w_ij deg^-1/2[i];
GCNConv computes x @ W first, propagates (scatter-add of messages at the target), then adds
the bias. ReLU after every layer but the last. SimGNN attention pooling or mean pooling, then
softmax, L2 normalisation (F.normalize, eps 1e-12) or nothing. Everything in float64 from
float32 inputs.

Run from this directory: python3 make_golden.py > golden.txt
"""

import numpy as np

IMAGE = (808, 608)


def select_nodes(kps, capacity):
    """The `capacity` strongest keypoints by response, ties to the earlier one."""
    order = sorted(range(len(kps)), key=lambda i: (-kps[i][2], i))
    return order[:capacity]


def edge_list(pos, edge):
    """Directed edges (source, target, weight) of the graph, without self-loops."""
    n = len(pos)
    kind = edge[0]
    if kind == "distance":
        p = pos
    else:
        diag = np.sqrt(IMAGE[0] ** 2 + IMAGE[1] ** 2)
        p = pos / diag
    d2 = ((p[:, None, :] - p[None, :, :]) ** 2).sum(-1)
    if kind == "knn":
        k = edge[1]
        radius = np.full(n, np.inf)
        if k < n - 1:
            for i in range(n):
                others = np.sort(np.delete(d2[i], i))
                radius[i] = others[k - 1]
    src, dst, w = [], [], []
    for i in range(n):
        for j in range(n):
            if i == j:
                continue
            if kind == "distance":
                weight = np.sqrt(d2[i, j])
            else:
                sigma = float(np.float32(edge[-1]))
                weight = np.exp(-d2[i, j] / (2 * sigma * sigma))
                if kind == "knn" and not (d2[i, j] <= radius[i] or d2[i, j] <= radius[j]):
                    continue
            src.append(j)
            dst.append(i)
            w.append(weight)
    return np.array(src, dtype=np.int64), np.array(dst, dtype=np.int64), np.array(w)


def gcn_norm(src, dst, w, n):
    loop = np.arange(n)
    src = np.concatenate([src, loop])
    dst = np.concatenate([dst, loop])
    w = np.concatenate([w, np.ones(n)])
    deg = np.zeros(n)
    np.add.at(deg, dst, w)
    dis = deg ** -0.5
    return src, dst, dis[src] * w * dis[dst]


def gcn_conv(x, weight, bias, src, dst, norm):
    h = x @ weight
    out = np.zeros((x.shape[0], weight.shape[1]))
    np.add.at(out, dst, norm[:, None] * h[src])
    return out + bias


def encoder(desc, pos, case, tensors):
    widths = case["widths"]
    x = desc.astype(np.float64) * case["input_scale"]
    src, dst, w = edge_list(pos, case["edge"])
    src, dst, norm = gcn_norm(src, dst, w, len(pos))
    at = 0
    layers = len(widths) - 1
    for l in range(layers):
        i, o = widths[l], widths[l + 1]
        weight = tensors[at:at + i * o].reshape(i, o)
        at += i * o
        bias = tensors[at:at + o]
        at += o
        x = gcn_conv(x, weight, bias, src, dst, norm)
        if l + 1 < layers:
            x = np.maximum(x, 0.0)
    d = widths[-1]
    if case["pooling"] == "attention":
        w_att = tensors[at:at + d * d].reshape(d, d)
        c = np.tanh(x.mean(0) @ w_att)
        a = 1.0 / (1.0 + np.exp(-(x @ c)))
        h = (a[:, None] * x).sum(0)
    else:
        h = x.mean(0)
    if case["output"] == "softmax":
        e = np.exp(h - h.max())
        h = e / e.sum()
    elif case["output"] == "l2":
        h = h / max(np.linalg.norm(h), 1e-12)
    return h


def tensor_count(case):
    widths = case["widths"]
    n = sum(i * o + o for i, o in zip(widths[:-1], widths[1:]))
    if case["pooling"] == "attention":
        n += widths[-1] ** 2
    return n


def make_tensors(rng, case):
    widths = case["widths"]
    parts = []
    for i, o in zip(widths[:-1], widths[1:]):
        a = np.sqrt(6.0 / (i + o))
        parts.append(rng.uniform(-a, a, i * o))
        parts.append(rng.normal(0.0, 0.1, o))
    if case["pooling"] == "attention":
        d = widths[-1]
        a = np.sqrt(6.0 / (2 * d))
        parts.append(rng.uniform(-a, a, d * d))
    return np.concatenate(parts).astype(np.float32)


def f(v):
    return repr(float(v))


def emit(name, case, seed):
    rng = np.random.default_rng(seed)
    n = case["keypoints"]
    xs = rng.uniform(0.0, IMAGE[0] - 1.0, n).astype(np.float32)
    ys = rng.uniform(0.0, IMAGE[1] - 1.0, n).astype(np.float32)
    resp = rng.permutation(n).astype(np.float32) * np.float32(0.001) + np.float32(0.01)
    desc = rng.integers(0, 161, (n, 128))
    desc[rng.random((n, 128)) < 0.4] = 0
    tensors = make_tensors(rng, case)
    assert len(tensors) == tensor_count(case)

    kps = [(xs[i], ys[i], resp[i]) for i in range(n)]
    chosen = select_nodes(kps, case["capacity"])
    pos = np.array([[float(xs[i]), float(ys[i])] for i in chosen])
    emb = encoder(desc[chosen], pos, case, tensors.astype(np.float64))

    edge = case["edge"]
    print(f"case {name}")
    print(f"capacity {case['capacity']}")
    print(f"image {IMAGE[0]} {IMAGE[1]}")
    print("edge " + " ".join(str(e) if isinstance(e, (int, str)) else f(np.float32(e)) for e in edge))
    print(f"pooling {case['pooling']}")
    print(f"output {case['output']}")
    print(f"input_scale {f(case['input_scale'])}")
    print("widths " + " ".join(str(w) for w in case["widths"]))
    print(f"keypoints {n}")
    for i in range(n):
        print(f"kp {f(xs[i])} {f(ys[i])} {f(resp[i])}")
    for i in range(n):
        print("desc " + " ".join(str(int(b)) for b in desc[i]))
    print(f"tensors {len(tensors)} " + " ".join(f(v) for v in tensors))
    print(f"embedding {len(emb)} " + " ".join(f(v) for v in emb))
    print("end")


CASES = [
    ("distance_attention_softmax_selected", dict(
        capacity=32, keypoints=40, edge=("distance",), pooling="attention", output="softmax",
        input_scale=1.0 / 512.0, widths=[128, 16, 8, 4])),
    ("gaussian_attention_identity_padded", dict(
        capacity=24, keypoints=17, edge=("gaussian", 0.1), pooling="attention", output="identity",
        input_scale=1.0 / 512.0, widths=[128, 12, 8, 6])),
    ("knn_mean_l2", dict(
        capacity=20, keypoints=20, edge=("knn", 4, 0.15), pooling="mean", output="l2",
        input_scale=1.0 / 512.0, widths=[128, 8, 8, 8])),
    ("gaussian_mean_softmax_padded", dict(
        capacity=16, keypoints=9, edge=("gaussian", 0.25), pooling="mean", output="softmax",
        input_scale=1.0 / 256.0, widths=[128, 10, 5, 3])),
    ("distance_attention_l2_two_layers", dict(
        capacity=20, keypoints=13, edge=("distance",), pooling="attention", output="l2",
        input_scale=1.0 / 512.0, widths=[128, 6, 4])),
]

if __name__ == "__main__":
    print("# floor-gcn golden vectors, made by make_golden.py (numpy " + np.__version__ + ")")
    for seed, (name, case) in enumerate(CASES):
        emit(name, case, 1000 + seed)
