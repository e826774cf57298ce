"""The reference pack firmware (firmware/): its core's unit tests on the host, and the
ATmega2560 image's size.

The core's C unit tests (firmware/test/test_core.c, built with the host's C compiler
against board/native.c) check the CRC's check value, the docs' worked example byte for
byte (its CRCs come from Python's binascii in tests/test_pack_protocol.py, an independent
implementation), the NAKs of the field grammar, a BEND's exact step counts, a dwell, a
WIND's switch and travel limit, and power cuts after every byte of an EEPROM write (the
record is the old one or the new one, never torn). The image must fit the Mega with room
to spare. The protocol itself is checked on the running image in simavr by
tests/test_firmware_conformance.py. Skipped, with the reason, without avr-gcc / simavr.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

from rtrkit.model.robot import load_robot
from rtrkit.pack import firmware as F
from rtrkit.pack import protocol as P

PROBLEM = F.toolchain_problem()
pytestmark = pytest.mark.skipif(PROBLEM is not None, reason=f"firmware: {PROBLEM}")


def test_core_unit_tests_pass_on_the_host(tmp_path: Path) -> None:
    (tmp_path / "rtr_config.h").write_text(F.config_header(load_robot("planar-6")))
    res = subprocess.run(
        ["make", "-s", "-C", str(F.FIRMWARE_DIR), "native-test", f"OUT={tmp_path}"],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stdout + res.stderr
    assert "all firmware core tests passed" in res.stdout


def test_the_image_fits_the_mega_with_room_to_spare() -> None:
    elf = F.build_image(load_robot("paper-prototype"))
    size = (elf.parent / "size.txt").read_text()
    flash = int(re.search(r"Program:\s+(\d+) bytes", size).group(1))  # type: ignore[union-attr]
    ram = int(re.search(r"Data:\s+(\d+) bytes", size).group(1))  # type: ignore[union-attr]
    # the ATmega2560: 256 KiB flash, 8 KiB SRAM; "room to spare": at most a quarter of the
    # flash and 60 % of the SRAM statically, leaving >= 3 KiB for the stack (whose deepest
    # use, a line's decoding and its reply, is under 1 KiB)
    assert flash <= 256 * 1024 // 4, size
    assert ram <= int(0.6 * 8192), size
    nm = subprocess.run(["avr-nm", "-S", str(elf)], capture_output=True, text=True, check=True)
    sizes = {
        ln.split()[3]: int(ln.split()[1], 16)
        for ln in nm.stdout.splitlines()
        if len(ln.split()) == 4
    }
    # the reply window: 32 compact records (the reply's text is regenerated from them,
    # byte for byte), not 32 x 240 bytes of text, which would not fit the SRAM
    assert sizes["window"] <= 32 * 64
    assert sizes["window"] < 0.25 * 8192


def test_a_robot_the_protocol_cannot_carry_is_refused() -> None:
    from rtrkit.model.errors import PackError

    rb = load_robot("planar-6")
    fast = rb.model_copy(
        update={
            "actuation": rb.actuation.model_copy(
                update={"rail": rb.actuation.rail.model_copy(update={"max_speed_m_s": 1.0})}
            )
        }
    )
    with pytest.raises(PackError, match="steps/s"):
        F.FirmwareConfig.of(fast)


def test_the_config_matches_the_robot_file() -> None:
    """Independent arithmetic: 3200 microsteps a turn, a 12 mm pitch on a 40 mm/turn belt
    is 960 steps; the trigger travel in winding steps."""
    rb = load_robot("planar-6")
    c = F.FirmwareConfig.of(rb)
    w = rb.actuation.winding
    assert c.rail_steps_per_pitch == round(rb.actuation.rail.pulley_pitch / 0.040 * 3200)
    assert c.trigger_steps == round(
        w.trigger_travel / (2 * 3.141592653589793 * w.pulley_radius) * 3200
    )
    assert c.joints == rb.n_joints <= P.MAX_JOINTS


def test_faults_map_to_the_harness_or_are_refused() -> None:
    from rtrkit.model.errors import PackError
    from rtrkit.pack.faults import FaultSpec

    rb = load_robot("planar-6")  # paired layout: joint 3's pulleys are 5 (lock) and 6
    got = F.harness_faults(
        [
            FaultSpec.parse(t)
            for t in ("no-switch:joint=3", "no-switch", "reset:after=4", "corrupt:rate=0.01:seed=3")
        ],
        rb,
    )
    assert got == [
        "--dead-switch=5,6",
        "--dead-switch=any",
        "--cut-nth-op=5",
        "--corrupt=0.01",
        "--seed=3",
    ]
    # the operation-armed faults, after=K counting completed operations as the Python pack
    got = F.harness_faults(
        [
            FaultSpec.parse(t)
            for t in ("no-switch:joint=3:after=2", "stall:motor=rail:after=4", "silent:after=9")
        ],
        rb,
    )
    assert got == ["--dead-switch=5,6", "--dead-after=2", "--stall-op=rail:4", "--silent-op=9"]
    for text in (
        "silent:joint=2",
        "corrupt:rate=0.1:after=2",
        "stall:joint=1:motor=winding",
        "kill:op=3",  # the Python pack's real power cut of its own process
        "reset:op=3",  # op= is the Python pack's
    ):
        with pytest.raises(PackError, match="--firmware"):
            F.harness_faults([FaultSpec.parse(text)], rb)
