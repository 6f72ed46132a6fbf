"""Agent checkpoints that hold tensors and plain data only, read with ``torch.load(weights_only=True)``.

A checkpoint comes back from a tracking store that several people (and their plugins) write to, so
reading one must never run code: Python's pickle would call whatever a crafted file names. Here the
file holds only torch tensors, str/int/float/bool/None and lists, tuples and dicts of them; gym spaces
are written as plain descriptions (``space_to_data``) and rebuilt (``space_from_data``). ``write`` refuses
anything else at save time, so a state that could not be read back safely is never written.
"""

from __future__ import annotations

import pickle
import zipfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from urbanexp.platform.errors import ConfigError, StoreError

FORMAT = 2  # checkpoints of format 1 pickled gym spaces and cannot be read safely
_PLAIN = (str, int, float, bool, type(None))


def space_to_data(space: gym.Space) -> dict[str, Any]:
    """A gym space as plain data (bounds as tensors): Box, Discrete, MultiDiscrete, MultiBinary and Dict of them."""
    if isinstance(space, gym.spaces.Dict):
        return {"type": "Dict", "spaces": {k: space_to_data(s) for k, s in space.spaces.items()}}
    if isinstance(space, gym.spaces.Box):
        return {
            "type": "Box",
            "low": torch.from_numpy(np.array(space.low)),
            "high": torch.from_numpy(np.array(space.high)),
            "dtype": np.dtype(space.dtype).name,
        }
    if isinstance(space, gym.spaces.Discrete):
        return {"type": "Discrete", "n": int(space.n), "start": int(space.start)}
    if isinstance(space, gym.spaces.MultiDiscrete):
        return {"type": "MultiDiscrete", "nvec": torch.from_numpy(np.array(space.nvec))}
    if isinstance(space, gym.spaces.MultiBinary):
        return {"type": "MultiBinary", "n": np.asarray(space.n).tolist()}
    raise ConfigError(
        f"a checkpoint cannot store a gym space of type {type(space).__name__}; "
        "supported: Dict, Box, Discrete, MultiDiscrete, MultiBinary"
    )


def space_from_data(data: dict[str, Any]) -> gym.Space:
    """The gym space that ``space_to_data`` described."""
    kind = data["type"]
    if kind == "Dict":
        return gym.spaces.Dict({k: space_from_data(s) for k, s in data["spaces"].items()})
    if kind == "Box":
        dtype = np.dtype(data["dtype"])
        return gym.spaces.Box(data["low"].numpy().astype(dtype), data["high"].numpy().astype(dtype), dtype=dtype)
    if kind == "Discrete":
        return gym.spaces.Discrete(data["n"], start=data["start"])
    if kind == "MultiDiscrete":
        return gym.spaces.MultiDiscrete(data["nvec"].numpy())
    if kind == "MultiBinary":
        return gym.spaces.MultiBinary(data["n"])
    raise KeyError(f"space type {kind!r}")


def plain(value: Any, where: str) -> Any:
    """``value`` with numpy scalars made Python numbers; raises ConfigError naming ``where`` for anything that is
    not a tensor, plain scalar, or list/tuple/dict of those (it would need pickle, which can run code on load)."""
    if isinstance(value, torch.Tensor) or isinstance(value, _PLAIN):
        return value
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict) and all(isinstance(k, _PLAIN) for k in value):
        return {k: plain(v, f"{where}.{k}") for k, v in value.items()}
    if type(value) in (list, tuple):  # not a namedtuple: its class would have to be unpickled
        return type(value)(plain(v, f"{where}[{i}]") for i, v in enumerate(value))
    raise ConfigError(
        f"{where} is a {type(value).__module__}.{type(value).__qualname__}; a checkpoint holds only "
        "torch tensors, str/int/float/bool/None and lists/tuples/dicts of them (plain keys): convert it in the "
        "agent's state() (a numpy array with torch.from_numpy)"
    )


def write(path: Path, data: dict[str, Any]) -> Path:
    """Save ``data`` (checked by ``plain``) with torch.save."""
    torch.save({"format": FORMAT, **plain(data, "checkpoint")}, path)
    return path


def read(path: str | Path) -> dict[str, Any]:
    """The data of a checkpoint, loaded with ``weights_only=True``; StoreError (one line) for a file that is no
    checkpoint, is damaged, or holds objects whose unpickling would run code (nothing of it is executed)."""
    try:
        data = torch.load(Path(path), map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise StoreError(f"agent checkpoint '{path}' does not exist") from None
    except pickle.UnpicklingError as exc:
        refused = _refused_global(str(exc))
        if refused is None:  # not an object torch refused: the bytes are no pickle it can read
            raise StoreError(f"cannot read agent checkpoint '{path}': it is damaged or no checkpoint") from None
        raise StoreError(
            f"refused agent checkpoint '{path}': it names {refused}, more than tensors and plain data, and "
            "loading it could run code; use only checkpoints written by this urbanexp (retrain, or re-save a "
            "trusted one with it)"
        ) from None
    except (OSError, RuntimeError, EOFError, ValueError, zipfile.BadZipFile) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise StoreError(f"cannot read agent checkpoint '{path}': it is damaged or no checkpoint ({first})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise StoreError(
            f"agent checkpoint '{path}' is not a format-{FORMAT} urbanexp checkpoint; retrain with this urbanexp"
        )
    return data


def _refused_global(message: str) -> str | None:
    """The global that torch's weights-only unpickler refused (``... unsupported GLOBAL posix.system ...``)."""
    words = message.replace("\n", " ").split()
    return next((words[i + 1] for i, w in enumerate(words[:-1]) if w == "GLOBAL"), None)
