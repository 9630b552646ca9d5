#!/usr/bin/env python3
"""Runs the Dockerfile's `builder` stage without Docker, for machines with no
container engine: the stage's COPY instructions copy from the build context
(git-tracked and untracked files, less .dockerignore) into SCRATCH/src (the
stage's WORKDIR /src), its RUN instructions run there with the stage's SHELL
and ARG defaults, with the absolute /out mapped to SCRATCH/out. Then it checks
that SCRATCH/out/bin/fwav is the real server (not the dependency layer's stub)
and that SCRATCH/out/config matches config/.

Uses the local Rust toolchain instead of the pinned image's, and approximates
COPY and .dockerignore (directory patterns as used in this repository).
A full release build: minutes of CPU.

    deploy/emulate-builder.py /tmp/fwav-builder
    deploy/emulate-builder.py /tmp/fwav-builder2 --seed-target /tmp/fwav-builder/src/target

--seed-target copies an earlier run's target/ in first, like a Docker layer
cache hit: the dependency build is then a no-op, and the check that the
exported binary is the real server (not a stale stub) is the interesting one.
"""

import fnmatch
import json
import os
import shutil
import subprocess
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def instructions(text):
    """(keyword, args) pairs with continuations joined and comments dropped."""
    out, cur = [], ""
    for raw in text.splitlines():
        t = raw.strip()
        if t.startswith("#") or (not t and not cur):
            continue
        if t.endswith("\\"):
            cur += t[:-1].strip() + " "
            continue
        cur += t
        kw, _, rest = cur.partition(" ")
        out.append((kw.upper(), rest.strip()))
        cur = ""
    return out


def ignored(patterns, path):
    for pat in patterns:
        p = pat.rstrip("/")
        if p.startswith("**/"):
            if p[3:] in path.split("/"):
                return True
        elif "*" in p:
            if fnmatch.fnmatch(os.path.basename(path), p):
                return True
        elif path == p or path.startswith(p + "/"):
            return True
    return False


def main():
    args = sys.argv[1:]
    seed = None
    if "--seed-target" in args:
        i = args.index("--seed-target")
        seed = args[i + 1]
        del args[i : i + 2]
    scratch = os.path.abspath(args[0] if args else "/tmp/fwav-builder")
    src, out = os.path.join(scratch, "src"), os.path.join(scratch, "out")
    if os.path.exists(scratch):
        sys.exit(f"{scratch} exists; give a new directory")
    os.makedirs(src)
    if seed:
        subprocess.run(["cp", "-a", seed, os.path.join(src, "target")], check=True)
    with open(os.path.join(REPO, ".dockerignore")) as f:
        patterns = [l.strip() for l in f if l.strip() and not l.startswith("#")]
    listed = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard"],
        cwd=REPO, capture_output=True, text=True, check=True,
    ).stdout.split()
    context = [f for f in listed if os.path.isfile(os.path.join(REPO, f)) and not ignored(patterns, f)]

    with open(os.path.join(REPO, "Dockerfile")) as f:
        steps = instructions(f.read())
    stage, shell = None, ["/bin/sh", "-c"]
    env = {k: v for k, v in os.environ.items() if not k.startswith("FWAV_")}
    for kw, rest in steps:
        if kw == "FROM":
            stage = rest.split()[-1]
            continue
        if stage != "builder":
            continue
        if kw == "SHELL":
            shell = json.loads(rest)
        elif kw == "WORKDIR":
            assert rest == "/src", rest
        elif kw == "ARG":
            k, _, v = rest.partition("=")
            env[k] = v
        elif kw == "COPY":
            *sources, dst = rest.split()
            dst = os.path.normpath(os.path.join(src, dst))
            for s in sources:
                s = s.rstrip("/")
                for f in context:
                    if s == ".":
                        rel = f
                    elif f == s:
                        rel = os.path.basename(f)
                    elif f.startswith(s + "/"):
                        rel = os.path.relpath(f, s)
                    else:
                        continue
                    target = os.path.join(dst, rel)
                    os.makedirs(os.path.dirname(target), exist_ok=True)
                    shutil.copy2(os.path.join(REPO, f), target)
            print(f"COPY {rest}", flush=True)
        elif kw == "RUN":
            print(f"RUN {rest[:90]}...", flush=True)
            subprocess.run(shell + [rest.replace("/out", out)], cwd=src, env=env, check=True)
        else:
            sys.exit(f"builder instruction {kw} not emulated")

    binary = os.path.join(out, "bin", "fwav")
    help_text = subprocess.run([binary, "--help"], capture_output=True, text=True, check=True).stdout
    assert "serve" in help_text and "health" in help_text, "stub binary exported"
    info = json.loads(subprocess.run([binary, "info"], capture_output=True, text=True, check=True).stdout)
    assert info["build"].endswith("release"), info["build"]
    print(f"builder stage OK: {binary} ({os.path.getsize(binary)} bytes), build {info['build']!r}")
    want = sorted(f for f in context if f.startswith("config/"))
    have = sorted("config/" + os.path.relpath(os.path.join(d, n), os.path.join(out, "config"))
                  for d, _, ns in os.walk(os.path.join(out, "config")) for n in ns)
    assert want == have, (want, have)
    print(f"config exported: {have or 'none (no config/ in the repository)'}")


if __name__ == "__main__":
    main()
