"""Checks that the workspace's declared rust-version is the one its dependency graph needs.

The graph is the locked packages that the workspace members build with (normal and build
dependencies, for this machine's target, all features on by default); the needed version is
the highest `rust-version` among them. Declaring less promises a toolchain that cannot build
the crate; declaring more turns away toolchains that can.
"""

import json
import subprocess
import sys


def version(v):
    return tuple(int(x) for x in v.split("."))[:2]


def main():
    host = next(
        line.split()[1]
        for line in subprocess.run(
            ["rustc", "-vV"], check=True, capture_output=True, text=True
        ).stdout.splitlines()
        if line.startswith("host:")
    )
    meta = json.loads(
        subprocess.run(
            ["cargo", "metadata", "--format-version", "1", "--locked",
             "--filter-platform", host],
            check=True, capture_output=True, text=True,
        ).stdout
    )
    packages = {p["id"]: p for p in meta["packages"]}
    nodes = {n["id"]: n for n in meta["resolve"]["nodes"]}
    members = set(meta["workspace_members"])
    needed, stack, seen = {}, list(members), set()
    while stack:
        pid = stack.pop()
        if pid in seen:
            continue
        seen.add(pid)
        for dep in nodes[pid]["deps"]:
            if any(k["kind"] in (None, "build") for k in dep["dep_kinds"]):
                stack.append(dep["pkg"])
    for pid in seen - members:
        rv = packages[pid].get("rust_version")
        if rv:
            needed[packages[pid]["name"] + " " + packages[pid]["version"]] = version(rv)
    need = max(needed.values())
    declared = {version(packages[m]["rust_version"]) for m in members}
    by = sorted(k for k, v in needed.items() if v == need)
    if declared != {need}:
        show = ", ".join(".".join(map(str, d)) for d in sorted(declared))
        print(f"msrv: rust-version is {show}, the locked dependencies need "
              f"{need[0]}.{need[1]} ({', '.join(by)})", file=sys.stderr)
        return 1
    print(f"msrv: rust-version {need[0]}.{need[1]} is what the dependencies need ({', '.join(by)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
