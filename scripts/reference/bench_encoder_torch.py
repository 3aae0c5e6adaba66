#!/usr/bin/env python3
"""PyTorch eager side of the encoder benchmark: the same VGG16-NetVLAD network, the same weights
(loaded from spl's safetensors) and the same preprocessed real images, timed the same way.

Usage: bench_encoder_torch.py WEIGHTS.json IMAGE_DIR REPEATS NORMALISATION_JSON

NORMALISATION_JSON is the `normalisation` line spl's side printed (channel order, scale, mean, std
of the weights' input normalisation as spl applies it), so both sides read one description of it.
"""
import json
import os
import sys
import time

import numpy as np
import torch
import torch.nn.functional as F
from PIL import Image
from safetensors.torch import load_file

torch.set_flush_denormal(True)


def forward(sd, convs, x, k):
    last = convs[-1]
    prev = None
    for i in convs:
        if prev is not None and i != prev + 2:
            x = F.max_pool2d(x, 2, 2)
        x = F.conv2d(x, sd[f"encoder.{i}.weight"], sd[f"encoder.{i}.bias"], padding=1)
        if i != last:
            x = F.relu(x)
        prev = i
    x = F.normalize(x.float(), dim=1)
    b, d = x.shape[:2]
    a = F.softmax(F.conv2d(x, sd["pool.conv.weight"].float()).view(b, k, -1), dim=1)
    xf = x.view(b, d, -1)
    v = torch.bmm(a, xf.transpose(1, 2)) - sd["pool.centroids"].float().unsqueeze(0) * a.sum(-1, keepdim=True)
    v = F.normalize(v, dim=2).reshape(b, -1)
    return F.normalize(v, dim=1)


def preprocess(path, norm):
    """An image as spl feeds it: 224x224, (pixel * scale - mean) / std per channel, in its order."""
    img = Image.open(path).convert("RGB").resize((224, 224), Image.BILINEAR)
    a = np.asarray(img, dtype=np.float32)
    if norm["channels"] == "bgr":
        a = a[:, :, ::-1]
    a = (a * np.float32(norm["scale"]) - np.array(norm["mean"], dtype=np.float32)) / np.array(norm["std"], dtype=np.float32)
    return torch.from_numpy(np.ascontiguousarray(a.transpose(2, 0, 1)))


def main():
    wpath, d = sys.argv[1], sys.argv[2]
    repeats = int(sys.argv[3])
    norm = json.loads(sys.argv[4])["normalisation"]
    m = json.load(open(wpath))
    sd = load_file(os.path.join(os.path.dirname(wpath), m["weights_file"]))
    k = m["architecture"]["clusters"]
    names = sorted(os.listdir(d))[:16]
    imgs = torch.stack([preprocess(os.path.join(d, n), norm) for n in names])
    convs = sorted({int(kk.split(".")[1]) for kk in sd if kk.startswith("encoder.")})
    for precision in ("Fp32", "Bf16"):
        if precision == "Bf16":
            sdp = {kk: (v.to(torch.bfloat16).contiguous(memory_format=torch.channels_last) if v.dim() == 4 and kk.startswith("encoder.")
                        else v.to(torch.bfloat16) if kk.startswith("encoder.") else v) for kk, v in sd.items()}
        else:
            sdp = sd
        for bs in (1, 8, 16):
            x = imgs[:bs]
            if precision == "Bf16":
                x = x.to(torch.bfloat16).contiguous(memory_format=torch.channels_last)
            with torch.no_grad():
                forward(sdp, convs, x, k)
                t = time.perf_counter()
                for _ in range(repeats):
                    y = forward(sdp, convs, x, k)
                s = time.perf_counter() - t
            print(json.dumps({"impl": f"pytorch eager {torch.__version__}", "precision": precision, "batch": bs,
                              "images_per_s": round(bs * repeats / s, 3), "threads": torch.get_num_threads()}))


if __name__ == "__main__":
    main()
