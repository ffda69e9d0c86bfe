"""A trained policy as a file, and its action: a feed-forward network in numpy, no learning library.

Every baseline (PPO, SAC, CMA-ES) ends as the same thing, a deterministic map from the
environment's observation (12 floats, ``schemabot/Forage-v0``) to an action p = (p₁, p₂)
(§4.3):

1. **normalise**: x = clip((obs − offset) / scale, −clip, clip) — for PPO and SAC the running
   statistics of skrl's observation preprocessor (``RunningStandardScaler``: offset = mean,
   scale = √var + ε, clip = 5); for CMA-ES the observation space's bounds (offset = centre,
   scale = half-width, no clip);
2. **layers**: x ← act(W x + b) for each layer (``tanh``, ``relu`` or ``identity``); the last
   gives the mean action in [−1, 1]² (PPO's and SAC's Gaussian mean, without its noise);
3. **output**: clipped to [−1, 1] and mapped affinely to the action space [0, 1] × [−1, 1] —
   the inverse of Gymnasium's ``RescaleAction`` wrapper the trainers train through.

The file is JSON (written atomically); the weights are float32, stored exactly as base64 of
their little-endian bytes (a 256 × 256 layer is 350 kB rather than 1.5 MB of decimals).  The
file also keeps what made it (``created_by``) and the training curve (``training``), so the
results of an experiment carry their own history.
"""

from __future__ import annotations

import base64
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from runtime import InputError
from runtime.files import atomic_write

FORMAT = "schemabot-policy/1"
ACTIVATIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "tanh": np.tanh,
    "relu": lambda x: np.maximum(x, 0.0),
    "identity": lambda x: x,
}
ACTION_LOW = (0.0, -1.0)  # p₁, p₂ (§4.3): the environment's action space
ACTION_HIGH = (1.0, 1.0)


@dataclass(frozen=True)
class Layer:
    """One affine layer and its activation: ``act(weight @ x + bias)``."""

    weight: np.ndarray  # (outputs, inputs) float32
    bias: np.ndarray  # (outputs,) float32
    activation: str = "identity"


@dataclass(frozen=True)
class Policy:
    """A deterministic feed-forward policy (see the module docstring)."""

    offset: np.ndarray  # (observations,) float64
    scale: np.ndarray  # (observations,) float64, > 0
    clip: float  # normalised observations are clipped to ±clip (inf: not clipped)
    layers: tuple[Layer, ...]
    created_by: dict[str, Any] = field(default_factory=dict)
    training: dict[str, Any] = field(default_factory=dict)

    @property
    def observations(self) -> int:
        return int(self.offset.shape[0])

    def act(self, observation: Sequence[float] | np.ndarray) -> tuple[float, float]:
        """The action p = (p₁, p₂) ∈ [0, 1] × [−1, 1] for one observation."""
        x = np.asarray(observation, dtype=np.float64)
        x = np.clip((x - self.offset) / self.scale, -self.clip, self.clip)
        for layer in self.layers:
            x = ACTIVATIONS[layer.activation](layer.weight.astype(np.float64) @ x + layer.bias.astype(np.float64))
        y = np.clip(x, -1.0, 1.0)
        low, high = np.array(ACTION_LOW), np.array(ACTION_HIGH)
        p = low + (y + 1.0) * 0.5 * (high - low)
        return float(p[0]), float(p[1])


def _encode(array: np.ndarray) -> dict[str, Any]:
    data = np.ascontiguousarray(array, dtype="<f4")
    return {"shape": list(data.shape), "float32_base64": base64.b64encode(data.tobytes()).decode("ascii")}


def _decode(item: Any, where: str) -> np.ndarray:
    if not isinstance(item, Mapping) or not isinstance(item.get("float32_base64"), str):
        raise ValueError(f"{where}: expected {{shape, float32_base64}}")
    shape = tuple(int(n) for n in item.get("shape", ()))
    data = np.frombuffer(base64.b64decode(item["float32_base64"], validate=True), dtype="<f4")
    if data.size != math.prod(shape):
        raise ValueError(f"{where}: {data.size} values for shape {shape}")
    return data.reshape(shape).astype(np.float32)


def policy_to_dict(policy: Policy) -> dict[str, Any]:
    """The JSON content of a policy file."""
    return {
        "format": FORMAT,
        "observation": {
            "offset": [float(v) for v in policy.offset],
            "scale": [float(v) for v in policy.scale],
            "clip": policy.clip if math.isfinite(policy.clip) else None,
        },
        "layers": [
            {"weight": _encode(layer.weight), "bias": _encode(layer.bias), "activation": layer.activation}
            for layer in policy.layers
        ],
        "created_by": policy.created_by,
        "training": policy.training,
    }


def policy_from_dict(data: Any, where: str) -> Policy:
    """A policy from the JSON content of its file; ValueError (one line, naming ``where``) if it is not one."""
    if not isinstance(data, Mapping) or data.get("format") != FORMAT:
        raise ValueError(f"{where}: not a policy file (expected format {FORMAT!r})")
    observation = data.get("observation") or {}
    offset = np.array(observation.get("offset", []), dtype=np.float64)
    scale = np.array(observation.get("scale", []), dtype=np.float64)
    clip = observation.get("clip")
    if offset.ndim != 1 or offset.shape != scale.shape or not np.all(scale > 0) or not np.all(np.isfinite(offset)):
        raise ValueError(f"{where}: observation offset and scale must be lists of equal length, scale > 0")
    layers = []
    width = offset.shape[0]
    for i, raw in enumerate(data.get("layers") or [], 1):
        if not isinstance(raw, Mapping):
            raise ValueError(f"{where}: layer {i}: expected a table")
        weight, bias = (
            _decode(raw.get("weight"), f"{where}: layer {i} weight"),
            _decode(raw.get("bias"), f"{where}: layer {i} bias"),
        )
        activation = raw.get("activation", "identity")
        if activation not in ACTIVATIONS:
            raise ValueError(
                f"{where}: layer {i}: activation {activation!r} (expected one of {', '.join(ACTIVATIONS)})"
            )
        if weight.ndim != 2 or weight.shape[1] != width or bias.shape != (weight.shape[0],):
            raise ValueError(
                f"{where}: layer {i}: weight {weight.shape} and bias {bias.shape} do not take {width} inputs"
            )
        if not (np.all(np.isfinite(weight)) and np.all(np.isfinite(bias))):
            raise ValueError(f"{where}: layer {i}: weights must be finite")
        layers.append(Layer(weight, bias, activation))
        width = weight.shape[0]
    if width != len(ACTION_LOW):
        raise ValueError(f"{where}: the last layer gives {width} values, expected {len(ACTION_LOW)} (p1, p2)")
    return Policy(
        offset,
        scale,
        float(clip) if clip is not None else math.inf,
        tuple(layers),
        dict(data.get("created_by") or {}),
        dict(data.get("training") or {}),
    )


def save_policy(policy: Policy, path: str | Path) -> Path:
    """Write ``policy`` to ``path`` (JSON, atomically: a crash leaves the old file or none)."""
    path = Path(path)
    atomic_write(path, json.dumps(policy_to_dict(policy), indent=1, sort_keys=True) + "\n")
    return path


def load_policy(path: str | Path) -> Policy:
    """Read a policy file; :class:`InputError` with one line if it is missing or is not one."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path}: no such policy file (an experiment's train tables write them: docs/rl.md)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read the policy file ({exc.__class__.__name__})") from None
    try:
        return policy_from_dict(json.loads(text), str(path))
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not valid JSON ({exc.msg}, line {exc.lineno})") from None
    except (ValueError, TypeError) as exc:
        raise InputError(str(exc)) from None


__all__ = ["FORMAT", "Layer", "Policy", "load_policy", "policy_from_dict", "policy_to_dict", "save_policy"]
