#!/usr/bin/env python3
"""Make the TorchScript fixtures of `spl-extract --model` with PyTorch (seeded, so reproducible).

Writes into crates/spl-encoder/tests/fixtures/torchscript/:
  tiny.pt            a scripted descriptor network: conv 3x3 (3->8) + ReLU + global average
                     pooling + linear to 16 dimensions; input [B, 3, H, W] float32, output [B, 16]
  tiny_input.npy     a random input batch [2, 3, 16, 16] (float32)
  tiny_output.npy    tiny.pt's output on it [2, 16] (float32)
  wrong_4d.pt        wrong on purpose: returns the 4-D feature map [B, 8, H, W]
  wrong_grey.pt      wrong on purpose: expects 1 input channel

With --vgg NAME.json it instead exports our VGG16-NetVLAD(+WPCA) with the weights of that manifest
(the architecture from the manifest, the tensors from the .safetensors beside it) as a scripted
module, NAME.pt beside the manifest (models/built/ is not committed: the file is large). The
forward is the one of crates/spl-encoder/src/net.rs: the VGG16 trunk up to conv5_3 before its
ReLU, NetVLAD (L2 over channels, 1x1-conv soft-assignment, residuals, intra- and L2
normalisation, cluster-major), optional WPCA as a 1x1 conv and a last L2 normalisation. Feed it
the manifest's normalisation (--normalise imagenet for the offline default).

Run (the CPU wheel must match the libtorch that tch links, 2.11):
  python3 -m venv /tmp/tsvenv && /tmp/tsvenv/bin/pip install torch==2.11.0 numpy
  /tmp/tsvenv/bin/python scripts/make_torchscript_fixtures.py
  /tmp/tsvenv/bin/python scripts/make_torchscript_fixtures.py \
      --vgg models/built/offline-imagenet-vgg16-netvlad8-gp-dayright.json
"""
import argparse
import json
import struct
import os

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "crates", "spl-encoder", "tests", "fixtures", "torchscript")


class Tiny(nn.Module):
    def __init__(self, cin: int = 3):
        super().__init__()
        self.conv = nn.Conv2d(cin, 8, 3, padding=1)
        self.fc = nn.Linear(8, 16)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        f = F.relu(self.conv(x))
        return self.fc(f.mean(dim=(2, 3)))


class Wrong4d(nn.Module):
    def __init__(self):
        super().__init__()
        self.conv = nn.Conv2d(3, 8, 3, padding=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.conv(x)


def save(module: nn.Module, name: str) -> torch.jit.ScriptModule:
    scripted = torch.jit.script(module.eval())
    path = os.path.join(OUT, name)
    scripted.save(path)
    print(f"wrote {path} ({os.path.getsize(path)} bytes)")
    return scripted


def tiny_fixtures() -> None:
    os.makedirs(OUT, exist_ok=True)
    torch.manual_seed(31)
    tiny = save(Tiny(), "tiny.pt")
    save(Wrong4d(), "wrong_4d.pt")
    save(Tiny(cin=1), "wrong_grey.pt")
    x = torch.randn(2, 3, 16, 16, generator=torch.Generator().manual_seed(5))
    with torch.no_grad():
        y = tiny(x)
    np.save(os.path.join(OUT, "tiny_input.npy"), x.numpy().astype(np.float32))
    np.save(os.path.join(OUT, "tiny_output.npy"), y.numpy().astype(np.float32))
    print(f"tiny.pt on tiny_input.npy {tuple(x.shape)} -> tiny_output.npy {tuple(y.shape)}")


def read_safetensors(path: str) -> dict:
    """The tensors of a safetensors file (F32 or F64), as float32 torch tensors."""
    dtypes = {"F32": np.float32, "F64": np.float64}
    with open(path, "rb") as f:
        (n,) = struct.unpack("<Q", f.read(8))
        header = json.loads(f.read(n))
        data = f.read()
    out = {}
    for key, v in header.items():
        if key == "__metadata__":
            continue
        a, b = v["data_offsets"]
        arr = np.frombuffer(data[a:b], dtype=dtypes[v["dtype"]]).reshape(v["shape"])
        out[key] = torch.from_numpy(arr.astype(np.float32))
    return out


class VggNetVlad(nn.Module):
    def __init__(self, arch: dict):
        super().__init__()
        layers, cin = [], arch["in_channels"]
        for b, block in enumerate(arch["trunk"]):
            for cout in block:
                layers += [nn.Conv2d(cin, cout, 3, padding=1), nn.ReLU()]
                cin = cout
            if b + 1 < len(arch["trunk"]):
                layers.append(nn.MaxPool2d(2, 2))
        self.encoder = nn.Sequential(*layers[:-1])  # conv5_3 before its ReLU
        self.k, self.d = arch["clusters"], cin
        self.centroids = nn.Parameter(torch.zeros(self.k, self.d))
        self.conv = nn.Conv2d(self.d, self.k, 1, bias=arch["assignment_bias"])
        w = arch["whiten_dim"]
        self.has_wpca = w is not None
        self.wpca = nn.Conv2d(self.k * self.d, w if w is not None else 1, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        f = F.normalize(self.encoder(x), p=2.0, dim=1)
        b = f.shape[0]
        a = self.conv(f).view(b, self.k, -1).softmax(1)
        xf = f.view(b, self.d, -1)
        v = torch.bmm(a, xf.transpose(1, 2)) - self.centroids.unsqueeze(0) * a.sum(2, keepdim=True)
        v = F.normalize(v, p=2.0, dim=2).reshape(b, self.k * self.d)
        v = F.normalize(v, p=2.0, dim=1)
        if self.has_wpca:
            v = F.normalize(self.wpca(v.view(b, -1, 1, 1)).view(b, -1), p=2.0, dim=1)
        return v


def export_vgg(manifest_path: str) -> None:
    with open(manifest_path) as f:
        m = json.load(f)
    net = VggNetVlad(m["architecture"])
    tensors = read_safetensors(os.path.join(os.path.dirname(manifest_path), m["weights_file"]))
    state = {}
    for key, t in tensors.items():
        if key.startswith("pool."):
            key = key[len("pool."):]
        elif key.startswith("WPCA.0."):
            key = "wpca." + key[len("WPCA.0."):]
        state[key] = t
    if not net.has_wpca:
        state["wpca.weight"] = net.wpca.weight.detach()
        state["wpca.bias"] = net.wpca.bias.detach()
    net.load_state_dict(state, strict=True)
    out = os.path.splitext(manifest_path)[0] + ".pt"
    scripted = torch.jit.script(net.eval())
    scripted.save(out)
    with torch.no_grad():
        y = scripted(torch.zeros(1, 3, 64, 64))
    print(f"wrote {out} ({os.path.getsize(out)} bytes; output {tuple(y.shape)}, input {m['input']})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--vgg", metavar="NAME.json", help="export our VGG16-NetVLAD with these weights")
    a = ap.parse_args()
    if a.vgg:
        export_vgg(a.vgg)
    else:
        tiny_fixtures()


if __name__ == "__main__":
    main()
