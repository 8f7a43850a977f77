"""Fast DDS shared memory in ``/dev/shm``: which files a run owns, which are leaked, the cleans.

Fast DDS keeps its shared-memory transport in ``/dev/shm``: per participant a segment
(``fastdds_<guid>``) and per receiving port a segment (``fastdds_port<N>``), each with a lock
file (``_el`` / ``_sl``) and a mutex (``sem.fastdds_port<N>_mutex``).  A run owns the files its
processes map (``/proc/<pid>/maps``) of its domain's port range; a file is leaked when it still
exists after the run and no live process maps it.
"""
from __future__ import annotations

import glob
import os
import re
import subprocess
import sys

DDS_PORT_BASE, DDS_DOMAIN_GAIN = 7400, 250      # RTPS well-known ports: PB + DG * domain_id + ...


def shm_segments() -> set[str]:
    """Fast DDS shared-memory files currently in /dev/shm."""
    return set(glob.glob("/dev/shm/fastdds_*")) | set(glob.glob("/dev/shm/sem.fastdds_*"))


def shm_mapped_by(pids) -> set[str]:
    """The Fast DDS files in /dev/shm that the processes ``pids`` have mapped now."""
    out = set()
    for pid in pids:
        try:
            with open(f"/proc/{pid}/maps", encoding="utf-8", errors="replace") as f:
                for line in f:
                    i = line.find("/dev/shm/")
                    if i >= 0 and "fastdds" in line[i:]:
                        out.add(line[i:].strip().removesuffix(" (deleted)"))
        except OSError:
            continue
    return out


def own_shm_file(path: str, domain_id: int) -> bool:
    """A participant segment (``fastdds_<guid>``), or a port of ``domain_id``'s port range."""
    m = re.search(r"fastdds_port(\d+)", path)
    if m is None:
        return True
    lo = DDS_PORT_BASE + DDS_DOMAIN_GAIN * domain_id
    return lo <= int(m.group(1)) < lo + DDS_DOMAIN_GAIN


def shm_orphans(files) -> list[str]:
    """Those of ``files`` that still exist and that no live process maps (leaked, not in use)."""
    left = {f for f in files if os.path.exists(f)}
    if left:
        pids = [int(d) for d in os.listdir("/proc") if d.isdigit()]
        left -= shm_mapped_by(pids)
    return sorted(left)


def shm_unlocked_ports(domain_id: int) -> list[str]:
    """``domain_id``'s port segments that have no lock file and that no process maps (with their
    mutexes): what :func:`shm_drop_unlocked_ports` removes.

    Fast DDS marks a port in use with a lock file (``fastdds_port<N>_el`` / ``_sl``), and ``fastdds
    shm clean`` finds ports by it.  Segments without one are left here after every SIGKILL test
    (the victim's unicast port, there again once the clean had removed it), and after a test
    run that was itself killed; the tool never finds them.  One was on a happy-path run's leak
    list here, after the clean (a soak repeats every domain, so such files meet later runs)."""
    files = []
    for path in glob.glob("/dev/shm/fastdds_port*"):
        name = os.path.basename(path)
        if re.fullmatch(r"fastdds_port\d+", name) and own_shm_file(path, domain_id) \
                and not os.path.exists(path + "_el") and not os.path.exists(path + "_sl"):
            files += [path, f"/dev/shm/sem.{name}_mutex"]
    return shm_orphans(files)


def shm_drop_unlocked_ports(domain_id: int) -> list[str]:
    """Remove :func:`shm_unlocked_ports`; the files removed.  A segment no process maps is no
    process's port, so nothing in use goes; files of other domains are never touched."""
    gone = []
    for path in shm_unlocked_ports(domain_id):
        try:
            os.remove(path)
            gone.append(path)
        except FileNotFoundError:
            pass
    return gone


def shm_clean() -> bool:
    """Remove the Fast DDS shared-memory files whose owner process is gone (``fastdds shm
    clean``; files of live processes stay) - what a SIGKILLed or watchdog-ended node leaves.

    The ``fastdds`` tool runs on this interpreter (its ``bin/fastdds`` wrapper would take
    whatever ``python3`` is first on PATH, which may lack the tool's ``psutil``).  A clean that
    fails says so on stderr and returns False (the leak check then shows what is left); it is
    never skipped silently, and it never ends a run."""
    tool = os.path.join(sys.prefix, "tools", "fastdds", "fastdds.py")
    try:
        r = subprocess.run([sys.executable, tool, "shm", "clean"], capture_output=True, text=True, timeout=60)
        out, ok = r.stdout + r.stderr, r.returncode == 0 and "zombie" in r.stdout
    except (OSError, subprocess.TimeoutExpired) as e:
        out, ok = str(e), False
    if not ok:
        print(f"fastdds shm clean failed: {out.strip()[-500:]}", file=sys.stderr, flush=True)
    return ok
