"""The live protocol's state message is laid out once, in Rust (`STATE_FIELDS`, `STATE_BYTES`,
`PROTOCOL_VERSION`, `KIND_STATE` in crates/fulcrum-sim/src/agent/live/protocol.rs); this test
holds the standard-library client (`fulcrum.live`) to that table, so the two cannot drift apart."""

import dataclasses
import re
import struct
from pathlib import Path

from fulcrum import live

PROTOCOL = Path(__file__).resolve().parents[2] / "fulcrum-sim" / "src" / "agent" / "live" / "protocol.rs"

# The client's names for the table's fields where they differ (the Python field says what it is).
RENAMED = {"penetration": "wall_penetration"}
VECTORS = {"handle", "handle_velocity", "force", "tip_estimate", "tip_true", "fulcrum_estimate"}


def rust_table() -> list[tuple[str, int]]:
    text = PROTOCOL.read_text()
    block = re.search(r"pub const STATE_FIELDS: \[\(&str, usize\); (\d+)\] = \[(.*?)\];", text, re.S)
    assert block, f"STATE_FIELDS not found in {PROTOCOL}"
    fields = [(name, int(n)) for name, n in re.findall(r'\("(\w+)", (\d+)\)', block.group(2))]
    assert len(fields) == int(block.group(1))
    return fields


def rust_const(name: str) -> str:
    m = re.search(rf"pub const {name}: \w+ = ([^;]+);", PROTOCOL.read_text())
    assert m, name
    return m.group(1)


def test_the_client_state_has_the_table_fields_in_order():
    names = [f.name for f in dataclasses.fields(live.State)]
    assert names[0] == "seq"
    assert names[1:] == [RENAMED.get(n, n) for n, _ in rust_table()]
    for name, width in rust_table():
        assert width == (3 if name in VECTORS else 1), (name, width)


def test_the_client_frame_sizes_follow_from_the_table():
    table = rust_table()
    numbers = sum(w for n, w in table if n not in ("phase", "stop"))
    # Binary: version, kind, u64 seq, then each number an f64, then the phase and stop bytes.
    assert live.STATE_BYTES == 2 + 8 + 8 * numbers + 2 == eval(rust_const("STATE_BYTES"))  # noqa: S307
    assert live.VERSION == int(rust_const("PROTOCOL_VERSION"))
    assert live.KIND_STATE == int(rust_const("KIND_STATE"))
    # Text: seq, the word `state`, then one word per number, the phase and the stop.
    words = 2 + sum(w for _, w in table)
    t = 0.5
    frame = struct.pack("<BBQd", live.VERSION, live.KIND_STATE, 7, t) + struct.pack(
        f"<{numbers - 1}d", *range(numbers - 1)
    ) + bytes([0, 0])
    s = live.parse_state(frame)
    assert (s.seq, s.t) == (7, t)
    text = " ".join(["7", "state"] + ["0.5"] + ["1"] * (numbers - 1) + ["slide", "-"])
    assert len(text.split()) == words
    assert live.parse_state(text.encode()).phase == "slide"
