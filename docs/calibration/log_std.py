"""Prints the torque log-stds (`policy.log_std`: bending x, bending y, axial; natural log of
the std in torque limits) and the stds of trained policies (issue 13, calibration experiment 38).

    python3 docs/calibration/log_std.py models/standup/dgn/seed0/final.safetensors ...

Standard library only: a safetensors file is an 8-byte little-endian header length, a JSON
header, then the tensors' bytes (float32 here).
"""

import json
import math
import struct
import sys


def log_std(path):
    with open(path, "rb") as f:
        blob = f.read()
    (n,) = struct.unpack("<Q", blob[:8])
    header = json.loads(blob[8 : 8 + n])
    begin, end = header["policy.log_std"]["data_offsets"]
    data = blob[8 + n + begin : 8 + n + end]
    return struct.unpack(f"<{len(data) // 4}f", data)


def main():
    print("model,log_std_x,log_std_y,log_std_axial,std_x,std_y,std_axial")
    for path in sys.argv[1:]:
        ls = log_std(path)
        cells = [f"{v:.2f}" for v in ls] + [f"{math.exp(v):.3g}" for v in ls]
        print(",".join([path] + cells))


if __name__ == "__main__":
    main()
