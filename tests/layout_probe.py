"""Run by tests/test_installed_layout.py with an installed executable's interpreter: prints hb_common's file."""

import hb_common

if __name__ == '__main__':
    print(hb_common.__file__)
