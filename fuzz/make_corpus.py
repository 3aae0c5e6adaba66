"""Writes the seed corpus of the fuzz targets (fuzz/corpus/<target>/): a few
small valid files of each kind and a few hostile ones. Run from fuzz/ with a
Python that has numpy: `python make_corpus.py`. The files are committed;
this script says how they were made."""
import io
import pickle
import struct

import numpy as np


def write(target, name, data):
    with open(f"corpus/{target}/{name}", "wb") as f:
        f.write(data)


def npy_bytes(arr, allow_pickle=False):
    b = io.BytesIO()
    np.save(b, arr, allow_pickle=allow_pickle)
    return b.getvalue()


# --- pickle: whole .npy object arrays, and bare pickles --------------------
rows = np.empty((3, 2), dtype=object)
rows[0] = [0, [0, 1]]
rows[1] = [1, np.array([2, 3])]
rows[2] = [2, np.int64(4)]
write("pickle", "valid_rows.npy", npy_bytes(rows, allow_pickle=True))
table = np.empty(2, dtype=object)
table[0] = [0, list(range(3))]
table[1] = [5, np.array([[1], [2]], order="F")]
write("pickle", "valid_ranges_fortran.npy", npy_bytes(table, allow_pickle=True))
for proto in (2, 4, 5):
    write("pickle", f"valid_list_p{proto}.pkl", pickle.dumps([[0, [1, 2]], [1, [3]]], protocol=proto))
write("pickle", "valid_array_p2.pkl", pickle.dumps(np.array([[0, 1], [1, 2]], dtype=np.int32), protocol=2))
# Hostile: deep nesting, a self-containing list, an exponential share, a
# huge range, a wrapping TUPLE2, a huge query index.
write("pickle", "hostile_deep.pkl", b"\x80\x02" + b"]" * 3000 + b"a" * 2999 + b".")
write("pickle", "hostile_cycle.pkl", b"\x80\x02]q\x00h\x00a.")
write("pickle", "hostile_share.pkl", b"\x80\x02K\x01" + b"q\x00h\x00\x86" * 60 + b".")
write("pickle", "hostile_range.pkl", b"\x80\x02c__builtin__\nrange\n(K\x00\x8a\x08" + struct.pack("<q", 2**62) + b"tR.")
write("pickle", "hostile_tuple_past_mark.pkl", b"\x80\x02K\x01(K\x02\x86t.")
write("pickle", "hostile_query_index.pkl", pickle.dumps([[10**15, [1]]], protocol=2))

# --- npy_header -------------------------------------------------------------
write("npy_header", "valid_f4.npy", npy_bytes(np.arange(6, dtype="<f4").reshape(2, 3)))
write("npy_header", "valid_f8_fortran.npy", npy_bytes(np.asfortranarray(np.arange(6, dtype="<f8").reshape(2, 3))))
write("npy_header", "valid_u1.npy", npy_bytes(np.arange(4, dtype=np.uint8)))
write("npy_header", "valid_i8_empty.npy", npy_bytes(np.zeros((0, 2), dtype="<i8")))
v2 = bytearray(npy_bytes(np.arange(2, dtype="<i4")))
write("npy_header", "valid_i4.npy", bytes(v2))


def header(shape_text, descr="<f4", version=1):
    d = f"{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape_text}, }}\n".encode()
    if version == 1:
        return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(d)) + d
    return b"\x93NUMPY\x02\x00" + struct.pack("<I", len(d)) + d


write("npy_header", "hostile_overflow.npy", header("(4611686018427387904, 4)"))
write("npy_header", "hostile_zero_huge.npy", header("(0, 9223372036854775808)"))
write("npy_header", "hostile_trailing.npy", header("(2,)") + b"\x00" * 12)
write("npy_header", "hostile_hlen.npy", b"\x93NUMPY\x02\x00\xff\xff\xff\x7f{")
write("npy_header", "hostile_rank.npy", header("(" + ", ".join(["1"] * 70) + ")") + b"\x00" * 4)

# --- ground_truth_csv -------------------------------------------------------
write("ground_truth_csv", "valid_header.csv", b"query,reference\n0,1\n0,2\n1,\n2,5\n")
write("ground_truth_csv", "valid_bom_crlf.csv", b"\xef\xbb\xbf0,1\r\n1,2\r\n# note\r\n2,3\r\n")
write("ground_truth_csv", "valid_query_list.txt", b"1, 3..5\n7..=8\n")
write("ground_truth_csv", "hostile_first_row.csv", b"0,x5\n1,2\n")
write("ground_truth_csv", "hostile_huge_query.csv", b"1000000000000000,1\n")
write("ground_truth_csv", "hostile_range.txt", b"0..18446744073709551615\n")
write("ground_truth_csv", "hostile_utf8.csv", b"0,1\r\n\xff,2\r\n")

# --- positions_csv ------------------------------------------------------------
write("positions_csv", "valid_plain.csv", b"0.1,0.2\n0.3,0.4\n")
write("positions_csv", "valid_header_bom_cr.csv", b"\xef\xbb\xbfx,y\r1,2\r\n3.5e2, -4\n")
write("positions_csv", "hostile_first_row.csv", b"1a,2b\n3,4\n")
write("positions_csv", "hostile_nan.csv", b"1,2\nnan,3\n")
write("positions_csv", "hostile_columns.csv", b"x,y,z\n1,2,3\n")

# --- safetensors ----------------------------------------------------------------


def safetensors(header, data=b""):
    h = header.encode()
    return struct.pack("<Q", len(h)) + h + data


write("safetensors", "valid_two.safetensors", safetensors(
    '{"__metadata__":{"format":"pt"},"b":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},'
    '"w":{"dtype":"F64","shape":[1,1],"data_offsets":[8,16]}}', struct.pack("<ffd", 1.0, 2.0, 3.0)))
write("safetensors", "valid_empty.safetensors", safetensors("{}"))
write("safetensors", "valid_u8_zero.safetensors", safetensors(
    '{"z":{"dtype":"U8","shape":[0,3],"data_offsets":[0,0]},"u":{"dtype":"U8","shape":[3],"data_offsets":[0,3]}}', b"abc"))
write("safetensors", "hostile_header_len.safetensors", struct.pack("<Q", 2**63) + b"{}")
write("safetensors", "hostile_shape_overflow.safetensors", safetensors(
    '{"t":{"dtype":"F64","shape":[4611686018427387904,4],"data_offsets":[0,0]}}'))
write("safetensors", "hostile_offsets.safetensors", safetensors(
    '{"t":{"dtype":"F32","shape":[1],"data_offsets":[0,18446744073709551615]}}', b"abcd"))
write("safetensors", "hostile_overlap.safetensors", safetensors(
    '{"a":{"dtype":"U8","shape":[2],"data_offsets":[0,2]},"b":{"dtype":"U8","shape":[2],"data_offsets":[1,3]}}', b"abc"))
write("safetensors", "hostile_deep_json.safetensors", safetensors('{"t":' + "[" * 5000 + "]" * 5000 + "}"))

# --- manifest -------------------------------------------------------------------


def manifest(architecture, extra=""):
    return (
        '{"format":"spl-encoder-weights/1","id":"t","description":"d","paper_weights":false,'
        f'"architecture":{architecture},"input":{{"kind":"imagenet-rgb"}},"flatten":"cluster-major",'
        f'"weights_file":"t.safetensors","provenance":{{"source":"hand"}}{extra}}}'
    ).encode()


TINY = '{"trunk":[[4],[5]],"in_channels":3,"clusters":2,"assignment_bias":false,"whiten_dim":null}'
write("manifest", "valid_tiny.json", manifest(TINY))
write("manifest", "valid_vgg16_whiten.json", manifest(
    '{"trunk":[[64,64],[128,128],[256,256,256],[512,512,512],[512,512,512]],"in_channels":3,'
    '"clusters":64,"assignment_bias":true,"whiten_dim":4096}').replace(
    b'{"kind":"imagenet-rgb"}', b'{"kind":"caffe-bgr","mean":[104.0,117.0,123.0]}'))
write("manifest", "hostile_clusters.json", manifest(
    '{"trunk":[[512]],"in_channels":3,"clusters":9223372036854775807,"assignment_bias":false,"whiten_dim":null}'))
write("manifest", "hostile_empty_trunk.json", manifest(
    '{"trunk":[],"in_channels":3,"clusters":2,"assignment_bias":false,"whiten_dim":null}'))
write("manifest", "hostile_deep.json", manifest(TINY, ',"x":' + "[" * 3000 + "]" * 3000))
write("manifest", "hostile_truncated.json", manifest(TINY)[:-40])
