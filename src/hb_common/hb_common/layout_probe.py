"""Tiny executable used only by tests/test_installed_layout.py to check the installed layout."""


def main():
    print('hb_common layout ok')


if __name__ == '__main__':
    main()
