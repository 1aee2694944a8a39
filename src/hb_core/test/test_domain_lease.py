"""domain_lease: two holders never share a domain id; the kernel frees a dead holder's; none left is an error."""

import subprocess
import sys
import textwrap

import pytest

from hb_core.domain_lease import (DOMAIN_IDS, DomainsExhausted, holder, lease_domain, link_lock_path, try_lease,
                                  try_lease_link)

HOLDER = textwrap.dedent("""
    import sys
    from pathlib import Path
    from hb_core.domain_lease import lease_domain
    lease = lease_domain(Path(sys.argv[1]))
    print(lease.domain_id, flush=True)
    sys.stdin.read()            # hold it until the test closes our stdin or kills us
""")


def _holder(directory):
    """A process that leases a domain in ``directory``; returns (process, its domain id)."""
    proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(directory)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    assert line.strip(), f"the holder leased nothing (status {proc.poll()})"
    return proc, int(line)


def _stop(proc):
    if proc.poll() is None:
        proc.kill()
        proc.wait()
    proc.stdout.close()
    proc.stdin.close()


def test_candidates_are_valid_fast_dds_ids_without_the_default():
    assert 0 not in DOMAIN_IDS and min(DOMAIN_IDS) == 1
    assert all(1 <= d <= 101 or 215 <= d <= 232 for d in DOMAIN_IDS)
    assert len(set(DOMAIN_IDS)) == len(DOMAIN_IDS) == 101 + 18


def test_two_leases_in_one_process_never_get_the_same_id(tmp_path):
    leases = [lease_domain(tmp_path) for _ in range(5)]
    assert [lease.domain_id for lease in leases] == [1, 2, 3, 4, 5]
    leases[1].release()
    leases[1].release()                         # idempotent
    again = lease_domain(tmp_path)
    assert again.domain_id == 2 and not leases[1].held
    for lease in [*leases, again]:
        lease.release()


def test_a_lease_held_by_another_process_is_skipped_and_freed_when_that_process_dies(tmp_path):
    proc, theirs = _holder(tmp_path)
    try:
        assert try_lease(theirs, tmp_path) is None
        with lease_domain(tmp_path) as mine:
            assert mine.domain_id != theirs
        proc.kill()                             # no clean exit: the kernel drops the flock
        proc.wait(timeout=10)
        freed = try_lease(theirs, tmp_path)
        assert freed is not None and freed.domain_id == theirs
        freed.release()
    finally:
        _stop(proc)


def test_skipped_ids_are_not_taken(tmp_path):
    with lease_domain(tmp_path, skip={1, 2}) as lease:
        assert lease.domain_id == 3


def test_no_free_domain_raises_naming_the_lock_directory(tmp_path):
    held = [lease_domain(tmp_path, candidates=(7, 8)) for _ in range(2)]
    with pytest.raises(DomainsExhausted, match=rf"all 2 candidate ids are leased.*{tmp_path}.*ROS_DOMAIN_ID"):
        lease_domain(tmp_path, candidates=(7, 8))
    for lease in held:
        lease.release()


LINK_HOLDER = textwrap.dedent("""
    import sys
    from pathlib import Path
    from hb_core.domain_lease import try_lease_link
    lease = try_lease_link(int(sys.argv[2]), Path(sys.argv[1]))
    print("held" if lease is not None else "refused", flush=True)
    sys.stdin.read()
""")


def test_a_link_held_by_another_process_is_refused_naming_it_and_freed_when_it_dies(tmp_path):
    proc = subprocess.Popen([sys.executable, "-c", LINK_HOLDER, str(tmp_path), "50101"], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "held"
        assert try_lease_link(50101, tmp_path) is None
        assert holder(link_lock_path(50101, tmp_path)) == f"pid {proc.pid}"
        with try_lease_link(50102, tmp_path) as other:      # another port is another link
            assert other is not None and other.port == 50102
        proc.kill()
        proc.wait(timeout=10)
        freed = try_lease_link(50101, tmp_path)
        assert freed is not None and freed.port == 50101 and freed.held
        freed.release()
        assert try_lease(50101, tmp_path) is not None       # a domain's lock is another file
    finally:
        _stop(proc)
