"""The one PGM reader: P5 and P2, comments, maxval scaling, bad files."""

import numpy as np
import pytest

from mapg_robot.pgm import PgmError, read_pgm


def test_p5_with_comment_and_p2_scaled():
    img = np.array([[0, 205], [254, 255]], dtype=np.uint8)
    p5 = b"P5\n# a comment\n2 2\n255\n" + img.tobytes()
    np.testing.assert_array_equal(read_pgm(p5), img)
    p2 = b"P2\n2 2\n15\n0 15\n15 0\n"
    np.testing.assert_array_equal(read_pgm(p2), [[0, 255], [255, 0]])


@pytest.mark.parametrize("data,needle", [(b"P6\n1 1\n255\n\x00\x00\x00", "magic"), (b"P5\n2 2\n255\n\x00", "truncated"),
                                         (b"P5\n2", "incomplete"), (b"P5\n1 1\n65535\n\x00\x00", "16-bit")])
def test_bad_files(data, needle):
    with pytest.raises(PgmError, match=needle):
        read_pgm(data, "map.pgm")
