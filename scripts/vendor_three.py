"""Update the vendored three.js (src/mhpsim/viz/vendor/), a developer's step, never run at run time.

    npm pack three@0.170.0            # fetches three-0.170.0.tgz from the npm registry
    python scripts/vendor_three.py three-0.170.0.tgz

Takes ``build/three.module.min.js`` and ``LICENSE`` from the npm tarball, and turns the ES
module into a classic script (so the replay page can inline it without module loading):
the file's single trailing ``export{local as Name, ...}`` becomes ``return {Name: local,
...}`` of a function whose result is ``globalThis.THREE``.  Nothing else changes.
Writes three.min.js, LICENSE and provenance.json (version, sha256 of the tarball and of
both files).
"""
import hashlib
import json
import re
import sys
import tarfile
from pathlib import Path

OUT = Path(__file__).resolve().parents[1] / "src" / "mhpsim" / "viz" / "vendor"


def main(tgz: str) -> None:
    raw = Path(tgz).read_bytes()
    with tarfile.open(tgz) as tar:
        src = tar.extractfile("package/build/three.module.min.js").read().decode()
        lic = tar.extractfile("package/LICENSE").read().decode()
        version = json.loads(tar.extractfile("package/package.json").read())["version"]
    if re.search(r"^\s*import[\s{*]", src, re.M) or "import(" in src:
        raise SystemExit("this three.js build imports other files; only a single-file build can be inlined")
    m = list(re.finditer(r"export\s*\{([^}]*)\}\s*;?\s*$", src))
    if len(m) != 1:
        raise SystemExit("expected one trailing export statement")
    names = []
    for item in m[0].group(1).split(","):
        parts = item.strip().split(" as ")
        local, name = (parts[0], parts[-1])
        if not re.fullmatch(r"[\w$]+", local) or not re.fullmatch(r"[\w$]+", name):
            raise SystemExit(f"unexpected export item {item!r}")
        names.append(f"{name}:{local}")
    body = src[: m[0].start()]
    out = (f"/* three.js r{version.split('.')[1]} ({version}), MIT licence (LICENSE beside this file); "
           "build/three.module.min.js from the npm package, its export list turned into globalThis.THREE "
           "by scripts/vendor_three.py */\n"
           "globalThis.THREE=(function(){\"use strict\";\n" + body + "\nreturn{" + ",".join(names) + "};})();\n")
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "three.min.js").write_text(out)
    (OUT / "LICENSE").write_text(lic)
    prov = {"package": "three", "version": version, "source": "https://registry.npmjs.org/three (npm pack)",
            "tarball_sha256": hashlib.sha256(raw).hexdigest(),
            "three.min.js_sha256": hashlib.sha256(out.encode()).hexdigest(),
            "LICENSE_sha256": hashlib.sha256(lic.encode()).hexdigest(), "exports": len(names)}
    (OUT / "provenance.json").write_text(json.dumps(prov, indent=1) + "\n")
    print(f"three {version}: {len(out):,} bytes, {len(names)} exports -> {OUT}")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    main(sys.argv[1])
