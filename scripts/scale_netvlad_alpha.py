"""Scratch weights for measuring NetVLAD's soft-assignment sharpness (issue 14).

`spl-weights fit` sets alpha by NetVLAD's top-1/top-2 rule and stores the assignment
convolution as alpha * normalised centroid (`pool.conv.weight`). This writes a copy of a
fitted manifest and its weights with that convolution multiplied by SCALE, so the
assignment is sharper (SCALE > 1) or softer (< 1) and nothing else changes: same trunk,
same centroids. The copy's id and description say it is a scratch variant.

Usage: python scripts/scale_netvlad_alpha.py MANIFEST.json SCALE OUT_DIR
"""
import json
import pathlib
import sys

from safetensors.numpy import load_file, save_file


def main() -> int:
    if len(sys.argv) != 4:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    manifest_path, out_dir = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[3])
    scale = float(sys.argv[2])
    if not scale > 0:
        print(f"scale_netvlad_alpha: SCALE must be > 0, got {sys.argv[2]}", file=sys.stderr)
        return 2
    m = json.loads(manifest_path.read_text())
    weights = manifest_path.parent / m["weights_file"]
    tensors = load_file(str(weights))
    if "pool.conv.weight" not in tensors:
        print(f"scale_netvlad_alpha: {weights} has no pool.conv.weight", file=sys.stderr)
        return 1
    tensors["pool.conv.weight"] = tensors["pool.conv.weight"] * scale
    alpha = m["provenance"]["report"]["alpha"] * scale
    tag = f"alpha-x{scale:g}"
    out_dir.mkdir(parents=True, exist_ok=True)
    name = f"{m['id']}-{tag}"
    save_file(tensors, str(out_dir / f"{name}.safetensors"))
    m["id"] = f"scratch-{name}"
    m["weights_file"] = f"{name}.safetensors"
    m["description"] = (
        f"SCRATCH, for measuring the assignment sharpness only: {m['id']} is "
        f"{manifest_path.name} with alpha x{scale:g} ({alpha:.2f}). " + m["description"]
    )
    m["provenance"]["report"]["alpha"] = alpha
    m["provenance"]["alpha_scaled_from"] = {"manifest": str(manifest_path), "scale": scale}
    (out_dir / f"{name}.json").write_text(json.dumps(m, indent=2) + "\n")
    print(out_dir / f"{name}.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
