"""Regenerate the shipped files of the bad-input corpus (tests/bad_inputs/files/).

    .venv/bin/python tests/bad_inputs/make_files.py

Deterministic: the same bytes every time (the MCAPs are built from fixed records). The
corpus itself is manifest.yaml; tests/test_bad_inputs.py runs it. Files that need a real
run (a finished run log, a long identification log) are made by the test at session start.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent / "files"


def w(name: str, data) -> None:
    p = HERE / name
    p.parent.mkdir(parents=True, exist_ok=True)
    if isinstance(data, str):
        data = data.encode()
    p.write_bytes(data)


def foreign_mcap() -> bytes:
    """A valid MCAP that no testbed command wrote: one ROS-like topic, no metadata."""
    import io

    from mcap.writer import Writer

    buf = io.BytesIO()
    wr = Writer(buf)
    wr.start(profile="", library="foreign-tool")
    sid = wr.register_schema("std_msgs/String", "jsonschema", b'{"type": "object"}')
    cid = wr.register_channel("/chatter", "json", sid)
    for i in range(5):
        wr.add_message(cid, log_time=i * 1000, publish_time=i * 1000, data=json.dumps({"data": f"hi {i}"}).encode())
    wr.finish()
    return buf.getvalue()


def main() -> None:
    rng = np.random.default_rng(16)
    w("random.bin", rng.integers(0, 256, 2048, dtype=np.uint8).tobytes())
    w("empty.txt", b"")
    w("latin1.csv", "t,u1,u2,u3,u4\n0,1,1,0,0\n# caf\xe9\n".encode("latin-1"))
    w("garbage.mcap", "this is a text file named .mcap\n")
    w("foreign.mcap", foreign_mcap())
    # scenarios
    w("not_yaml.yaml", "name: broken\nvessels: [unclosed\n  - {name: x\n")
    w("top_list.yaml", "- S1\n- S2\n")
    w("unknown_key.yaml", "extends: S1\nname: unknown_key\ncolour: red\n")
    w("cycle_a.yaml", "extends: cycle_b.yaml\nname: cycle_a\n")
    w("cycle_b.yaml", "extends: cycle_a.yaml\nname: cycle_b\n")
    w("extends_missing.yaml", "extends: no_such_base.yaml\nname: extends_missing\n")
    w("in_wall.yaml", "extends: S1\nname: in_wall\nvessels:\n  - {name: leader, initial: {x: 30.0, y: -0.2}}\n")
    w("bad_type.yaml", "extends: S1\nname: bad_type\ntiming: {duration: long}\n")
    w("unknown_controller.yaml", "extends: S1\nname: unknown_controller\n"
                                 "vessels:\n  - {name: leader, controller: {name: warp_drive}}\n")
    # odd but valid scenarios: CRLF, BOM, no final newline (run briefly in the corpus)
    w("crlf_bom.yaml", b"\xef\xbb\xbf" + b"extends: S4\r\nname: crlf_bom\r\ntiming: {duration: 1.0}")
    # params.json for design_model
    w("params_list.json", "[12.9, 23.3]\n")
    w("params_unknown.json", json.dumps({"m11": 13.0, "warp": 1.0}))
    w("params_nan.json", '{"m11": NaN}')
    w("params_quadratic.json", json.dumps({"m11": 13.0, "Xuu": 2.0}))
    w("params_bad_json.json", '{"m11": 13.0,,}')
    # controller settings
    w("settings_list.json", "[1, 2, 3]\n")
    w("settings_bad.json", "{horizon: 8}\n")
    # studies
    w("study_unknown_key.yaml", "name: s\nscenarios: [S4]\ncolour: red\n"
                                "parameters:\n  - {name: m11, target: vessels.all.plant_params.m11, scale: [0.9, 1.1]}\n"
                                "design: {kind: oat}\n")
    w("study_unknown_scenario.yaml", "name: s\nscenarios: [S9]\n"
                                     "parameters:\n  - {name: m11, target: vessels.all.plant_params.m11, scale: [0.9, 1.1]}\n"
                                     "design: {kind: oat}\n")
    w("study_zero_samples.yaml", "name: s\nscenarios: [S4]\n"
                                 "parameters:\n  - {name: m11, target: vessels.all.plant_params.m11, range: [10, 14]}\n"
                                 "design: {kind: mc, samples: 0}\n")
    # thrust CSVs (testbed replay --thrust)
    w("thrust_missing_column.csv", "t,u1,u2,u3\n0,1,1,0\n1,2,2,0\n")
    w("thrust_nan.csv", "t,u1,u2,u3,u4\n0,1,1,0,0\n1,nan,1,0,0\n")
    w("thrust_text_cell.csv", "t,u1,u2,u3,u4\n0,1,1,0,0\n1,one,1,0,0\n")
    w("thrust_not_increasing.csv", "t,u1,u2,u3,u4\n0,1,1,0,0\n2,1,1,0,0\n1,1,1,0,0\n")
    w("thrust_short_row.csv", "t,u1,u2,u3,u4\n0,1,1,0,0\n1,1,1\n")
    w("thrust_late_start.csv", "t,u1,u2,u3,u4\n1,1,1,0,0\n2,1,1,0,0\n")
    w("state_log.csv", "t,x,y,psi,u,v,r\n0,0,0,0,0,0,0\n0.1,0,0,0,0,0,0\n")
    # odd but valid thrust CSVs
    w("thrust_crlf.csv", b"t,u1,u2,u3,u4\r\n0,2,2,0,0\r\n1,3,3,0,0\r\n")
    w("thrust_bom.csv", b"\xef\xbb\xbft,u1,u2,u3,u4\n0,2,2,0,0\n1,3,3,0,0\n")
    w("thrust_no_final_newline.csv", b"t,u1,u2,u3,u4\n0,2,2,0,0\n1,3,3,0,0")
    w("thrust_spaces.csv", b" t , u1 , u2 , u3 , u4 \n 0 , 2 , 2 , 0 , 0 \n 1.0 ,  3 , 3 , 0 , 0 \n\n")
    # identification logs (testbed identify)
    head = "t,x,y,psi,u1,u2,u3,u4\n"
    w("id_no_thrust.csv", "t,x,y,psi\n" + "".join(f"{0.1 * k:.1f},{0.01 * k},0,0\n" for k in range(50)))
    w("id_nan.csv", head + "".join(f"{0.1 * k:.1f},{'nan' if k == 7 else 0.01 * k},0,0,1,1,0,0\n" for k in range(50)))
    w("id_nonuniform.csv", head + "".join(f"{0.1 * k + (0.05 if k == 20 else 0):.2f},{0.01 * k},0,0,1,1,0,0\n"
                                          for k in range(50)))
    w("id_three_rows.csv", head + "0,0,0,0,1,1,0,0\n0.1,0,0,0,1,1,0,0\n0.2,0,0,0,1,1,0,0\n")
    w("id_zero_thrust.csv", head + "".join(f"{0.1 * k:.1f},0,0,0,0,0,0,0\n" for k in range(400)))
    w("id_half_velocities.csv", "t,x,y,psi,u1,u2,u3,u4,u,v\n0,0,0,0,1,1,0,0,0,0\n")


if __name__ == "__main__":
    main()
