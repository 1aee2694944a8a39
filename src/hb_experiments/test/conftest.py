"""hb_experiments's tests get the ``context`` fixture of the test-support module."""

from hb_common.testing import context  # noqa: F401 (the fixture)
