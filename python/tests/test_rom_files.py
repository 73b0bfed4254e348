"""ROM files are written and read safely: `Rom.save` writes regular files only, through an
exclusively created, randomly named temporary file renamed over the target (so planted
links are not followed, concurrent and killed saves leave a complete file), writes through
a symbolic link to the file it names; `Rom.load` refuses FIFOs, directories and devices
before opening them, compressed and repeated members and out-of-range metadata; pickling
needs no temporary directory.

The models are small analytic builds of the subcritical aerofoil (critical pair, K = 2, 3,
p = 1), as in test_cases.py."""

import json
import os
import pickle
import re
import signal
import stat
import subprocess
import sys
import threading
import time
import warnings
import zipfile

import numpy as np
import pytest

import lcorom

AF = lcorom.Aerofoil(beta3=-3.0, beta5=20.0)
# The temporary files a save makes: `.NAME.<16 hex digits>.tmp`.
TEMP = re.compile(r"^\.(?P<name>.+)\.[0-9a-f]{16}\.tmp$")


@pytest.fixture(scope="module")
def u():
    return 0.95 * AF.flutter_speed()


@pytest.fixture(scope="module")
def roms(u):
    return [lcorom.Rom.build(AF, u, ["critical"], order=k, param_order=1) for k in (2, 3)]


def archive(rom):
    """The bytes of the model's file, as pickling carries them."""
    fn, (data,) = rom.__reduce__()
    assert fn is lcorom._core._rom_from_bytes
    return data


def temps(d):
    return sorted(n for n in os.listdir(d) if n.endswith(".tmp"))


def test_save_writes_the_pickled_archive(roms, tmp_path):
    # Expected: the file is byte for byte the archive pickling carries, and differs between
    # the two models (so that the comparisons below can tell them apart).
    a, b = (archive(r) for r in roms)
    assert a != b and archive(roms[0]) == a
    p = tmp_path / "rom.npz"
    roms[0].save(p)
    assert p.read_bytes() == a
    assert archive(lcorom.Rom.load(p)) == a
    assert os.listdir(tmp_path) == ["rom.npz"]


def test_save_refuses_targets_that_are_not_regular_files(roms, tmp_path):
    # A FIFO (as /dev/null stands for devices: the real one is not touched), a directory,
    # a link to the FIFO and a dangling link: ValueError naming `path`, each left as it was.
    rom = roms[0]
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    sub = tmp_path / "sub"
    sub.mkdir()
    to_fifo = tmp_path / "to-fifo"
    to_fifo.symlink_to(fifo)
    dangling = tmp_path / "dangling"
    dangling.symlink_to(tmp_path / "missing")
    for target, phrase in [
        (fifo, "is a FIFO"),
        (sub, "is a directory"),
        (to_fifo, "is a symbolic link to a FIFO"),
        (dangling, "is a symbolic link that does not resolve"),
    ]:
        with pytest.raises(ValueError, match=rf"^path: {re.escape(str(target))} {phrase}"):
            rom.save(target)
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert sub.is_dir() and os.listdir(sub) == []
    assert os.readlink(to_fifo) == str(fifo)
    assert os.readlink(dangling) == str(tmp_path / "missing")
    assert not (tmp_path / "missing").exists()
    assert temps(tmp_path) == []


def test_a_planted_link_at_a_guessed_temporary_name_is_not_followed(roms, tmp_path):
    # The old temporary name was `.NAME.PID.tmp`: links planted there and at neighbouring
    # pids (one of them dangling) must neither be written through nor removed.
    victim = tmp_path / "victim"
    victim.write_bytes(b"precious")
    pid = os.getpid()
    links = [tmp_path / f".rom.npz.{pid + k}.tmp" for k in range(-3, 4)]
    for link in links:
        link.symlink_to(victim)
    dangling = tmp_path / f".rom.npz.{pid + 4}.tmp"
    dangling.symlink_to(tmp_path / "created-through-link")
    target = tmp_path / "rom.npz"
    for rom in roms:
        rom.save(target)
        assert target.read_bytes() == archive(rom)
    assert victim.read_bytes() == b"precious"
    assert all(os.readlink(link) == str(victim) for link in links)
    assert os.path.islink(dangling) and not (tmp_path / "created-through-link").exists()
    assert not any(TEMP.match(n) for n in os.listdir(tmp_path))


def test_a_symbolic_link_is_written_through(roms, tmp_path):
    # Documented: the file the link names is replaced (keeping its permissions), the link
    # stays the same link, and the temporary file lived beside the file (none is left).
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    real = b / "real.npz"
    real.write_bytes(b"old")
    real.chmod(0o640)
    link = a / "link.npz"
    link.symlink_to("../b/real.npz")
    roms[1].save(link)
    assert os.readlink(link) == "../b/real.npz"
    assert real.read_bytes() == archive(roms[1])
    assert stat.S_IMODE(real.stat().st_mode) == 0o640
    assert os.listdir(a) == ["link.npz"] and os.listdir(b) == ["real.npz"]


def test_concurrent_saves_to_one_path_leave_one_complete_file(roms, tmp_path):
    # 8 threads, 10 saves each, alternating models, started together: none fails, and the
    # file is then exactly one of the two archives.
    path = tmp_path / "shared.npz"
    start = threading.Barrier(8)
    errors = []

    def work(i):
        start.wait()
        for _ in range(10):
            try:
                roms[i % 2].save(path)
            except Exception as exc:  # reported below
                errors.append(exc)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(120)
    assert not any(t.is_alive() for t in threads)
    assert errors == []
    assert path.read_bytes() in {archive(r) for r in roms}
    assert archive(lcorom.Rom.load(path)) in {archive(r) for r in roms}
    assert os.listdir(tmp_path) == ["shared.npz"]


SAVER = """
import sys, lcorom
roms = [lcorom.Rom.load(p) for p in sys.argv[2:]]
k = 0
while True:
    roms[k % 2].save(sys.argv[1])
    k += 1
    if k % 5 == 0:
        print(k, flush=True)
"""


def test_a_killed_saver_leaves_the_target_complete(roms, tmp_path):
    # A process saving in a loop is killed with SIGKILL at varying moments: the target is
    # always one complete archive; a kill between creating and renaming the temporary file
    # can leave it behind, and then only under the name `.rom.npz.<16 hex>.tmp`.
    srcs = []
    for i, rom in enumerate(roms):
        p = tmp_path / f"src{i}.npz"
        rom.save(p)
        srcs.append(str(p))
    out = tmp_path / "out"
    out.mkdir()
    target = out / "rom.npz"
    expected = {archive(r) for r in roms}
    rng = np.random.default_rng(1)
    left = []
    for trial in range(4):
        proc = subprocess.Popen(
            [sys.executable, "-c", SAVER, str(target), *srcs], stdout=subprocess.PIPE, text=True
        )
        try:
            assert proc.stdout.readline().strip() == "5"
            time.sleep(rng.uniform(0.0, 0.05))
        finally:
            proc.send_signal(signal.SIGKILL)
            proc.wait(30)
            proc.stdout.close()
        assert proc.returncode == -signal.SIGKILL
        assert target.read_bytes() in expected, trial
        assert archive(lcorom.Rom.load(target)) in expected
        others = [n for n in os.listdir(out) if n != "rom.npz"]
        assert all(TEMP.match(n) and TEMP.match(n)["name"] == "rom.npz" for n in others), others
        left.append(len(others))
    print(f"temporary files left after {len(left)} kills: {left}")


def _arrays(path):
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def test_a_savez_compressed_repack_is_called_compressed(roms, tmp_path):
    src = tmp_path / "rom.npz"
    roms[0].save(src)
    plain, packed = tmp_path / "plain.npz", tmp_path / "packed.npz"
    np.savez(plain, **_arrays(src))
    np.savez_compressed(packed, **_arrays(src))
    assert archive(lcorom.Rom.load(plain)) == archive(roms[0])  # control
    with pytest.raises(ValueError) as info:
        lcorom.Rom.load(packed)
    msg = str(info.value)
    assert msg.startswith(f"{packed}: member `")
    assert "is compressed (deflate)" in msg and "numpy.savez, not savez_compressed" in msg
    assert "damaged" not in msg


def test_a_repeated_member_is_refused(roms, tmp_path):
    p = tmp_path / "twice.npz"
    roms[0].save(p)
    with zipfile.ZipFile(p) as z:
        right = z.read("right.npy")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # zipfile warns of the duplicate name
        with zipfile.ZipFile(p, "a") as z:
            z.writestr("right.npy", right)
    with zipfile.ZipFile(p) as z:
        assert [i.filename for i in z.infolist()].count("right.npy") == 2
    with pytest.raises(ValueError, match=rf"^{re.escape(str(p))}: .*`right.npy` more than once"):
        lcorom.Rom.load(p)


def test_out_of_range_metadata_is_refused(roms, tmp_path):
    src = tmp_path / "rom.npz"
    roms[0].save(src)
    good = _arrays(src)
    meta = json.loads(str(good["metadata"]))
    assert meta["forcing_rates"]
    for i, (field, value) in enumerate(
        [
            ("forcing_rates", [-1e308] + meta["forcing_rates"][1:]),
            ("forcing_rates", [-0.5] + meta["forcing_rates"][1:]),
            ("u0", -1e308),
            ("order", 9),
        ]
    ):
        p = tmp_path / f"bad{i}.npz"
        np.savez(p, **dict(good, metadata=np.array(json.dumps(dict(meta, **{field: value})))))
        with pytest.raises(ValueError, match=rf"^{re.escape(str(p))}: .*{field}"):
            lcorom.Rom.load(p)
    # A rate of 1e308 decays at once: it loads, and the response stays finite.
    p = tmp_path / "fast.npz"
    rates = [1e308] + meta["forcing_rates"][1:]
    np.savez(p, **dict(good, metadata=np.array(json.dumps(dict(meta, forcing_rates=rates)))))
    s = lcorom.Rom.load(p).simulate(meta["u0"], 10.0, alpha0=0.05)
    assert np.isfinite(s.y).all()


LOADER = """
import sys, lcorom
for p in sys.argv[1:]:
    try:
        lcorom.Rom.load(p)
        print("loaded", p)
    except ValueError as e:
        print(e)
"""


def test_load_refuses_fifos_directories_and_devices_at_once(tmp_path):
    # Opening a FIFO for reading blocks until a writer comes: the check must come first.
    # In a subprocess with a timeout, so that a hang fails the test rather than stalling it.
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    t0 = time.monotonic()
    run = subprocess.run(
        [sys.executable, "-c", LOADER, str(fifo), str(tmp_path), "/dev/zero"],
        capture_output=True, text=True, timeout=60, check=True,
    )
    assert time.monotonic() - t0 < 30
    lines = run.stdout.splitlines()
    assert lines == [
        f"path: {fifo} is a FIFO; a ROM is loaded from a regular file only",
        f"path: {tmp_path} is a directory; a ROM is loaded from a regular file only",
        "path: /dev/zero is a character device; a ROM is loaded from a regular file only",
    ]
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


PICKLER = """
import os, pickle, sys, tempfile
import numpy as np, lcorom
assert tempfile.tempdir is None and not os.path.exists(os.environ["TMPDIR"])
rom = lcorom.Rom.load(sys.argv[1])
data = pickle.dumps(rom)
back = pickle.loads(data)
assert pickle.dumps(back) == data
fn, (raw,) = back.__reduce__()
assert raw == open(sys.argv[1], "rb").read()
a = rom.simulate(float(sys.argv[2]), 20.0, alpha0=0.05)
b = back.simulate(float(sys.argv[2]), 20.0, alpha0=0.05)
np.testing.assert_array_equal(a.y, b.y)
print("ok", len(data))
"""


def test_pickling_needs_no_temporary_directory(roms, u, tmp_path):
    # TMPDIR (and TEMP, TMP) name a directory that does not exist: pickling and unpickling
    # still work and give the identical model (same archive, same trajectory).
    src = tmp_path / "rom.npz"
    roms[1].save(src)
    missing = str(tmp_path / "no-such-tmp")
    env = dict(os.environ, TMPDIR=missing, TEMP=missing, TMP=missing)
    run = subprocess.run(
        [sys.executable, "-c", PICKLER, str(src), repr(u)],
        env=env, capture_output=True, text=True, timeout=120,
    )
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith("ok ")
    assert not os.path.exists(missing)
    back = pickle.loads(pickle.dumps(roms[1]))
    assert archive(back) == archive(roms[1])


def test_a_failed_save_leaves_no_temporary_file(roms, tmp_path):
    plain = tmp_path / "plain"
    plain.write_bytes(b"x")
    with pytest.raises(OSError):
        roms[0].save(plain / "rom.npz")
    assert os.listdir(tmp_path) == ["plain"]
    if os.geteuid() != 0:  # root writes into read-only directories
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
        try:
            with pytest.raises(PermissionError):
                roms[0].save(ro / "rom.npz")
            assert os.listdir(ro) == []
        finally:
            ro.chmod(0o755)
