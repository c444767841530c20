"""The log contract: reading good logs and refusing bad ones with the row or column named."""

from __future__ import annotations

import math

import numpy as np
import pytest

from odometry.log import EncoderLog, LogError, from_arrays, read_log

GOOD = """t,lf,lb,rf,rb,gyro_z
0.0,100,-5,0,0,0.0
0.1,110,5,12,11,0.01
0.2,121,15,23,21,-0.02
"""


def write(tmp_path, text, name="log.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_reads_the_simulator_layout(tmp_path):
    log = read_log(write(tmp_path, GOOD))
    assert isinstance(log, EncoderLog)
    assert log.left_names == ("lf", "lb") and log.right_names == ("rf", "rb")
    assert log.left.dtype == np.int64 and log.left.shape == (3, 2)
    np.testing.assert_array_equal(log.t, [0.0, 0.1, 0.2])
    np.testing.assert_array_equal(log.rate(), [0.01, -0.02])
    left, right = log.interval_counts()
    np.testing.assert_array_equal(left, [[10, 10], [11, 10]])
    np.testing.assert_array_equal(right, [[12, 11], [11, 10]])
    assert log.n_intervals == 2
    assert log.period() == pytest.approx([0.1, 0.1])


def test_six_wheel_columns_keep_file_order_and_blank_lines_are_skipped(tmp_path):
    text = "rf,lf,t,lm,rm,gyro_z,lb,rb\n0,0,0,0,0,0,0,0\n\n1,2,0.5,3,4,0.1,5,6\n"
    log = read_log(write(tmp_path, text))
    assert log.left_names == ("lf", "lm", "lb")
    assert log.right_names == ("rf", "rm", "rb")
    np.testing.assert_array_equal(log.left[-1], [2, 3, 5])
    np.testing.assert_array_equal(log.right[-1], [1, 4, 6])


def test_first_row_gyro_is_unused_and_may_be_nan(tmp_path):
    log = read_log(write(tmp_path, "t,lf,rf,gyro_z\n0,0,0,nan\n1,1,1,0\n"))
    assert math.isnan(log.gyro_z[0])


def test_log_arrays_are_read_only(tmp_path):
    log = read_log(write(tmp_path, GOOD))
    with pytest.raises(ValueError):
        log.left[0, 0] = 1


@pytest.mark.parametrize(
    "text, fragments",
    [
        ("", ["empty file"]),
        ("t,lf,lb,rf,rb,gyro_z\n", ["no data rows"]),
        ("lf,lb,rf,rb,gyro_z\n0,0,0,0,0\n", ["missing column 't'"]),
        ("t,lf,lb,rf,rb\n0,0,0,0,0\n", ["missing column 'gyro_z'"]),
        ("t,lf,lb,gyro_z\n0,0,0,0\n", ["no right-side encoder"]),
        ("t,rf,rb,gyro_z\n0,0,0,0\n", ["no left-side encoder"]),
        ("t,lf,lb,rf,rb,mf,gyro_z\n0,0,0,0,0,0,0\n", ["unknown column 'mf'"]),
        ("t,lf,lb,rf,rb,gyro_z,speed\n0,0,0,0,0,0,0\n", ["unknown column 'speed'"]),
        ("t,lf,lf,rf,gyro_z\n0,0,0,0,0\n", ["column 'lf' appears twice"]),
        (GOOD + "0.3,130,25,30\n", ["row 4", "4 fields"]),
        (GOOD.replace("0.2,121,15,23,21", "0.2,121,15,23,21.5"), ["row 3", "'rb'", "integer"]),
        (GOOD.replace("0.1,110,5,", "0.1,abc,5,"), ["row 2", "'lf'", "integer"]),
        (GOOD.replace("0.1,110,5,", "0.1,nan,5,"), ["row 2", "'lf'"]),
        (GOOD.replace("0.1,110,5,", "0.1,,5,"), ["row 2", "'lf'"]),
        (GOOD.replace("0.1,110,5,", f"0.1,{2**60},5,"), ["row 2", "'lf'", "2**53"]),
        (GOOD.replace("0.2,121", "0.1,121"), ["row 3", "'t'", "strictly increasing"]),
        (GOOD.replace("0.2,121", "0.05,121"), ["row 3", "'t'", "strictly increasing"]),
        (GOOD.replace("0.2,121", "nan,121"), ["row 3", "'t'"]),
        (GOOD.replace("0.01", "nan"), ["row 2", "'gyro_z'"]),
        (GOOD.replace("-0.02", "inf"), ["row 3", "'gyro_z'"]),
        (GOOD.replace("-0.02", "fast"), ["row 3", "'gyro_z'", "number"]),
        (GOOD.replace("0.1,110,5,", "0.1,110\x00,5,"), ["line 3", "NUL byte"]),
    ],
)
def test_bad_logs_are_refused_naming_row_or_column(tmp_path, text, fragments):
    path = write(tmp_path, text)
    with pytest.raises(LogError) as info:
        read_log(path)
    message = str(info.value)
    assert "\n" not in message
    assert str(path) in message
    for fragment in fragments:
        assert fragment in message


def test_log_error_is_a_value_error():
    assert issubclass(LogError, ValueError)


def test_from_arrays_accepts_integral_floats_and_refuses_fractions():
    log = from_arrays([0, 1], [0, 0], [[0.0], [3.0]], [0, 2])
    assert log.left.dtype == np.int64 and log.right.shape == (2, 1)
    assert log.left_names == ("l0",) and log.right_names == ("r0",)
    with pytest.raises(LogError, match=r"row 2, column 'lb': count 3.5"):
        from_arrays([0, 1], [0, 0], [[0, 0], [3, 3.5]], [0, 2], left_names=["lf", "lb"])
    with pytest.raises(LogError, match="no right-side encoder"):
        from_arrays([0, 1], [0, 0], [[0], [1]], np.zeros((2, 0)))
    with pytest.raises(LogError, match="row 2, column 't'"):
        from_arrays([0, 0], [0, 0], [0, 1], [0, 1])
    with pytest.raises(LogError, match="shape"):
        from_arrays([0, 1, 2], [0, 0, 0], [0, 1], [0, 1, 2])


def test_a_log_that_is_not_utf8_text_is_refused_in_one_line(tmp_path):
    path = tmp_path / "binary.csv"
    path.write_bytes(b"t,lf,lb,rf,rb,gyro_z\n\xff\xfe\x00\x01\n")
    with pytest.raises(LogError, match="not a UTF-8 text CSV file"):
        read_log(path)
