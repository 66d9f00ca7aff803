"""bridge.cpu_steal: the share of CPU time the hypervisor took."""

from __future__ import annotations

import os

import pytest

from bridge.cpu_steal import CpuTimes, read_cpu_times, steal_fraction

STAT = ("cpu  100 5 40 800 10 1 4 50 30 0\n"
        "cpu0 50 2 20 400 5 1 2 25 15 0\n"
        "intr 12345\n")


def test_the_first_line_gives_the_total_without_guest_time_and_the_steal(tmp_path):
    path = tmp_path / "stat"
    path.write_text(STAT)
    # user nice system idle iowait irq softirq steal: guest (30) is already inside user
    assert read_cpu_times(str(path)) == CpuTimes(total=1010, steal=50)


@pytest.mark.parametrize("text", ["", "intr 1 2 3\n", "cpu 1 2 3\n", "cpu a b c d e f g h\n"])
def test_a_file_in_another_format_says_nothing(tmp_path, text):
    path = tmp_path / "stat"
    path.write_text(text)
    assert read_cpu_times(str(path)) is None


def test_no_file_says_nothing(tmp_path):
    assert read_cpu_times(str(tmp_path / "missing")) is None


def test_the_fraction_is_the_stolen_share_of_the_time_between_two_readings():
    assert steal_fraction(CpuTimes(1000, 50), CpuTimes(1400, 70)) == pytest.approx(0.05)
    assert steal_fraction(CpuTimes(1000, 50), CpuTimes(1000, 50)) is None  # no time passed
    assert steal_fraction(None, CpuTimes(1400, 70)) is None
    assert steal_fraction(CpuTimes(1000, 50), None) is None
    assert steal_fraction(CpuTimes(1000, 50), CpuTimes(1400, 40)) is None  # steal went back
    assert steal_fraction(CpuTimes(1000, 50), CpuTimes(1010, 80)) == 1.0  # idle went back


@pytest.mark.skipif(not os.path.exists("/proc/stat"), reason="no /proc/stat here")
def test_this_machine_reads_and_time_moves_forward():
    before = read_cpu_times()
    sum(i * i for i in range(200_000))  # some CPU time between the readings
    after = read_cpu_times()
    assert before is not None and after is not None
    assert after.total >= before.total and after.steal >= before.steal
    fraction = steal_fraction(before, after)
    assert fraction is None or 0.0 <= fraction <= 1.0
