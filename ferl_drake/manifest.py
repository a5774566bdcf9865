"""The policy manifest (models/policies/index.json): every policy by name, and where to get it.

Each entry names a policy's case, robot model, setting, seed, milestone, step count, SHA-256
and size, and its status: "current" (in the tree and in the wheel's reach) or "superseded"
(removed from the tree; ``commit`` names the commit that last held it). It replaces file-name
parsing: the analysis scripts and ``gym.make(policy=NAME)`` look names up here.

``fetch(name)`` returns a local, hash-checked file: the checkout's or installed package's copy
when it is there, else the user cache (``$FERL_DRAKE_CACHE``, else
``$XDG_CACHE_HOME/ferl_drake``, else ``~/.cache/ferl_drake``), else a download from a source
into the cache: ``source=`` or ``$FERL_POLICY_SOURCE`` — a local folder, an http(s) base URL
(``BASE/NAME.pt``), or a Hugging Face Hub model repo as ``hf://OWNER/REPO`` (its
``resolve/main/NAME.pt``). A download is streamed into a temporary file beside its place in the
cache, checked against the manifest's size and hash, and renamed into place only then: a
failed or cut-off download leaves nothing behind.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re
import shutil
import tempfile
import urllib.error
import urllib.request
from pathlib import Path

from ferl_drake.resources import data_dir

MANIFEST_FORMAT = "ferl_drake.manifest.v1"
NAME = re.compile(r"[A-Za-z0-9_.]+")
STATUSES = ("current", "superseded")
MAX_MANIFEST_BYTES = 1 << 20
MAX_POLICY_BYTES = 64 << 20  # as control.policy.MAX_FILE_BYTES: a policy is ~3 MB


class ManifestError(ValueError):
    """The manifest is malformed, a name is not in it, or a file does not match it."""


@dataclasses.dataclass(frozen=True)
class Entry:
    name: str
    case: str
    model: str  # the versioned robot model, e.g. "ranger_max_v2"
    setting: str  # "paper" (the shipped config of the case) or a named deviation, e.g. "ds0"
    seed: int
    milestone: str  # e.g. "8M"
    steps: int  # the step count the policy was exported at
    sha256: str
    size: int
    status: str
    commit: str = ""  # superseded: the commit that last held the file
    group: str = ""  # the policies judged together over seeds, e.g. "v2 ds0"

    @property
    def file(self) -> str:
        return f"{self.name}.pt"

    @property
    def robot(self) -> str | None:
        """The spec robot its name carries (resources.parse_policy_name); None: Ranger Max."""
        from ferl_drake.resources import parse_policy_name

        return parse_policy_name(self.name)["robot"]

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def manifest_path() -> Path:
    return data_dir() / "policies" / "index.json"


def load_manifest(path: str | Path | None = None) -> dict[str, Entry]:
    """Name -> Entry, every field checked (a ManifestError names the first problem)."""
    path = Path(path) if path is not None else manifest_path()
    if not path.is_file():
        raise ManifestError(f"policy manifest not found: {path}")
    if path.stat().st_size > MAX_MANIFEST_BYTES:
        raise ManifestError(f"policy manifest {path} is over {MAX_MANIFEST_BYTES:,} bytes")
    try:
        data = json.loads(path.read_text())
    except ValueError as e:
        raise ManifestError(f"policy manifest {path} is not JSON: {e}") from None
    if not isinstance(data, dict) or data.get("format") != MANIFEST_FORMAT \
            or not isinstance(data.get("policies"), dict):
        raise ManifestError(f"policy manifest {path} is not a {MANIFEST_FORMAT} file")
    fields = {f.name for f in dataclasses.fields(Entry)}
    out = {}
    for name, raw in data["policies"].items():
        where = f"policy manifest {path.name}: {name!r}"
        if not (isinstance(name, str) and NAME.fullmatch(name)):
            raise ManifestError(f"{where}: a name is letters, digits, _ and .")
        if not isinstance(raw, dict) or set(raw) - fields:
            raise ManifestError(f"{where}: entries take {sorted(fields - {'name'})}")
        try:
            e = Entry(name=name, **{k: v for k, v in raw.items() if k != "name"})
        except TypeError as err:
            raise ManifestError(f"{where}: {err}") from None
        if not (isinstance(e.sha256, str) and re.fullmatch(r"[0-9a-f]{64}", e.sha256)):
            raise ManifestError(f"{where}: sha256 must be 64 hex digits")
        if not (isinstance(e.size, int) and 0 < e.size <= MAX_POLICY_BYTES):
            raise ManifestError(f"{where}: size must be in 1..{MAX_POLICY_BYTES}")
        if e.status not in STATUSES:
            raise ManifestError(f"{where}: status must be one of {STATUSES}")
        if e.status == "superseded" and not e.commit:
            raise ManifestError(f"{where}: a superseded policy names the commit that has it")
        out[name] = e
    return out


def load_groups(path: str | Path | None = None) -> tuple[dict, dict]:
    """The manifest's two tables beside its entries: ``settings`` (a setting name → the config
    changes, ``ferl train --set``, its runs were trained with beyond the paper's: the shipped
    config of their case with the paper's feedforward, e.g. {"ds0":
    {"feedforward.double_stance_fraction": 0.0}}; "paper" is no change) and ``judged`` (a
    case → the group its claims are judged on now, e.g. {"ferl_varied": "v2 ds0"})."""
    path = Path(path) if path is not None else manifest_path()
    load_manifest(path)  # the format and every entry checked
    data = json.loads(path.read_text())
    settings, judged = data.get("settings", {}), data.get("judged", {})
    if not (isinstance(settings, dict) and all(
            isinstance(k, str) and re.fullmatch(r"[a-z0-9]+(_[a-z0-9]+)*", k)
            and isinstance(v, dict)
            and all(isinstance(x, str) for x in v) for k, v in settings.items())):
        raise ManifestError(f"policy manifest {path}: settings must map a lower-case name "
                            f"(words joined by _) to a mapping of config keys")
    if not (isinstance(judged, dict) and all(isinstance(k, str) and isinstance(v, str)
                                             for k, v in judged.items())):
        raise ManifestError(f"policy manifest {path}: judged must map a case to a group")
    return settings, judged


def entry(name: str, manifest: dict[str, Entry] | None = None) -> Entry:
    manifest = load_manifest() if manifest is None else manifest
    name = name[:-3] if name.endswith(".pt") else name
    if name not in manifest:
        raise ManifestError(f"no policy {name!r} in the manifest; current: "
                            f"{sorted(n for n, e in manifest.items() if e.status == 'current')}")
    return manifest[name]


def current(manifest: dict[str, Entry] | None = None, **match) -> list[Entry]:
    """The current entries whose fields equal `match` (e.g. case="rl", milestone="8M")."""
    manifest = load_manifest() if manifest is None else manifest
    return [e for e in manifest.values() if e.status == "current"
            and all(getattr(e, k) == v for k, v in match.items())]


def sha256_of(path: Path) -> str:
    from ferl_drake.atomic import sha256_file

    return sha256_file(path)


def cache_dir() -> Path:
    if os.environ.get("FERL_DRAKE_CACHE"):
        return Path(os.environ["FERL_DRAKE_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "ferl_drake"


def _matches(path: Path, e: Entry) -> bool:
    return path.is_file() and path.stat().st_size == e.size and sha256_of(path) == e.sha256


def fetch(name: str, source: str | None = None,
          manifest: dict[str, Entry] | None = None) -> Path:
    """A hash-checked local file of the manifest's policy `name` (see the module doc)."""
    e = entry(name, manifest)
    local = data_dir() / "policies" / e.file
    if local.is_file():
        if not _matches(local, e):
            raise ManifestError(f"{local}: its size or SHA-256 does not match the manifest "
                                f"(altered or truncated)")
        return local
    cached = cache_dir() / "policies" / e.sha256[:16] / e.file
    if cached.is_file():
        if _matches(cached, e):
            return cached
        cached.unlink()  # a damaged cache entry is fetched again
    source = source or os.environ.get("FERL_POLICY_SOURCE")
    if not source:
        raise ManifestError(f"policy {e.name!r} is not in this installation; set "
                            f"FERL_POLICY_SOURCE (a folder, an http(s) URL or hf://OWNER/REPO)"
                            + (f" or check out commit {e.commit}" if e.commit else ""))
    _download(_url(source, e.file), cached, e)
    return cached


def _url(source: str, file: str) -> str:
    if source.startswith("hf://"):
        return f"https://huggingface.co/{source[5:].strip('/')}/resolve/main/{file}"
    if re.match(r"https?://", source):
        return f"{source.rstrip('/')}/{file}"
    return Path(source, file).resolve().as_uri()


def _download(url: str, dest: Path, e: Entry) -> None:
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=dest.parent, prefix=f".{dest.name}.", suffix=".tmp")
    h, size = hashlib.sha256(), 0
    try:
        with os.fdopen(fd, "wb") as out:
            try:
                with urllib.request.urlopen(url, timeout=30) as resp:
                    while block := resp.read(1 << 20):
                        size += len(block)
                        if size > e.size:
                            raise ManifestError(f"{url}: more than the manifest's {e.size:,} "
                                                f"bytes")
                        h.update(block)
                        out.write(block)
            except (urllib.error.URLError, OSError, ValueError) as err:
                if isinstance(err, ManifestError):
                    raise
                reason = getattr(err, "reason", None) or err
                raise ManifestError(f"{url}: download failed ({reason})") from None
            out.flush()
            os.fsync(out.fileno())
        if size != e.size:
            raise ManifestError(f"{url}: {size:,} of {e.size:,} bytes (cut off)")
        if h.hexdigest() != e.sha256:
            raise ManifestError(f"{url}: its SHA-256 does not match the manifest")
        os.replace(tmp, dest)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_manifest(entries: dict[str, Entry], path: str | Path | None = None,
                   settings: dict | None = None, judged: dict | None = None) -> None:
    """Writes the manifest atomically; `settings` and `judged` None: the file's own kept."""
    from ferl_drake import atomic

    path = Path(path) if path is not None else manifest_path()
    if (settings is None or judged is None) and path.is_file():
        old = json.loads(path.read_text())
        settings = old.get("settings", {}) if settings is None else settings
        judged = old.get("judged", {}) if judged is None else judged
    data = {"format": MANIFEST_FORMAT, "settings": settings or {}, "judged": judged or {},
            "policies": {n: {k: v for k, v in e.to_dict().items() if k != "name"}
                         for n, e in sorted(entries.items())}}
    atomic.write_text(path, json.dumps(data, indent=1) + "\n")


def copy_into(folder: str | Path, names, manifest: dict[str, Entry] | None = None) -> None:
    """Copies manifest policies into `folder` as a source others can fetch from."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for n in names:
        shutil.copy2(fetch(n, manifest=manifest), folder / entry(n, manifest).file)
