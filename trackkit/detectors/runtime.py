"""Model runtimes: run a network file and return its outputs as named NumPy arrays.

The runtime is chosen by the model file's suffix (:func:`load_runtime`):

* ``.onnx`` -> :class:`OnnxRuntime` (onnxruntime; the CPU provider, with GPU execution providers
  put first when the installed build has them, unless ``device="cpu"``).
* ``.pt`` / ``.ts`` / ``.pth`` / ``.jit`` -> :class:`TorchRuntime` (a TorchScript archive,
  ``torch.jit.save``); ``.pt2`` -> a ``torch.export`` program (``torch.export.save``); an
  ``nn.Module`` object can be passed directly too. Pickled modules (``torch.save(model)``) are
  refused: unpickling one runs whatever code the file carries.

Both are optional extras (``pip install trackkit[onnx]`` / ``trackkit[torch]``) and are imported
only when a model of that kind is loaded.
"""
from __future__ import annotations

import pickle
import struct
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from ..errors import InputError

# what ``torch.load(weights_only=True)`` raises on a file that is not a checkpoint it accepts: the
# restricted unpickler's refusal (a pickled module, an unknown global) and garbage or truncated
# data (a bad zip archive or magic number, a short read, an opcode reading past the stack or memo,
# undecodable text, a short struct)
_NOT_A_WEIGHTS_FILE = (pickle.UnpicklingError, EOFError, RuntimeError, ValueError, LookupError, struct.error)

__all__ = ["ONNX_SUFFIXES", "TORCH_SUFFIXES", "OnnxRuntime", "Runtime", "TorchRuntime", "load_runtime"]

ONNX_SUFFIXES = (".onnx",)
TORCH_SUFFIXES = (".pt", ".ts", ".pth", ".jit", ".torchscript", ".pt2")

# GPU-capable onnxruntime providers, in preference order
_GPU_PROVIDERS = ("TensorrtExecutionProvider", "CUDAExecutionProvider", "ROCMExecutionProvider",
                  "CoreMLExecutionProvider", "DmlExecutionProvider")


class Runtime(Protocol):
    """A loaded network: ``run({input_name: array}) -> {output_name: array}``."""

    input_names: list[str]
    output_names: list[str]

    def run(self, inputs: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]: ...


class OnnxRuntime:
    """An ONNX model in an onnxruntime ``InferenceSession``.

    Args:
        path: ``.onnx`` file.
        device: ``"auto"`` (default: GPU providers first when the installed onnxruntime has
            them, CPU fallback), ``"gpu"`` (the same) or ``"cpu"`` (CPU provider only).
        providers: explicit provider list (overrides ``device``).
        threads: intra-op threads (0: onnxruntime's default).
    """

    def __init__(self, path: str | Path, device: str = "auto", providers: Sequence[str] | None = None,
                 threads: int = 0) -> None:
        try:
            import onnxruntime as ort
        except ImportError as exc:  # pragma: no cover - depends on the install
            raise InputError("onnxruntime is not installed: pip install 'trackkit[onnx]'",
                             path=path, field="model") from exc
        self.path = Path(path)
        if not self.path.exists():
            raise InputError("model file not found", path=path, field="model")
        if providers is None:
            providers = self.select_providers(device, ort.get_available_providers())
        opts = ort.SessionOptions()
        if threads:
            opts.intra_op_num_threads = int(threads)
        try:
            self.session = ort.InferenceSession(str(self.path), sess_options=opts, providers=list(providers))
        except Exception as exc:  # onnxruntime raises its own exception types
            raise InputError(f"cannot load ONNX model: {exc}", path=path, field="model") from exc
        self.providers = self.session.get_providers()
        self.input_names = [i.name for i in self.session.get_inputs()]
        self.output_names = [o.name for o in self.session.get_outputs()]

    @staticmethod
    def select_providers(device: str, available: Sequence[str]) -> list[str]:
        """Providers for ``device`` among ``available`` (CPU always last as the fallback)."""
        if device not in ("cpu", "gpu", "auto"):
            raise InputError(f"unknown device {device!r}; choose cpu, gpu or auto", field="device")
        chosen = [] if device == "cpu" else [p for p in _GPU_PROVIDERS if p in available]
        return [*chosen, "CPUExecutionProvider"]

    def run(self, inputs: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        missing = [n for n in self.input_names if n not in inputs]
        if missing:
            raise InputError(f"model input(s) {missing} not given (have {sorted(inputs)})",
                             path=self.path, field="inputs")
        feed = {n: inputs[n] for n in self.input_names}
        outs = self.session.run(self.output_names, feed)
        return dict(zip(self.output_names, outs))


class TorchRuntime:
    """A torch model: TorchScript archive, ``torch.export`` program (``.pt2``) or a module object.

    Loading a file runs no code: pickled ``nn.Module`` files (``torch.save(model)``) are refused
    with a message saying how to re-save them (unpickling a module executes whatever the file
    says; issue 17). ``torch.load`` is only ever called with ``weights_only=True``.

    The module is called as ``model(*inputs)`` in the order of ``input_names``. Its result may be a
    ``dict`` of tensors (names kept), a tuple/list (named by ``output_names``) or one tensor
    (named ``output_names[0]``).

    Args:
        model: path or ``nn.Module``.
        output_names: names for positional outputs (required when the model returns a tuple).
        input_names: names of the positional inputs (default ``["image"]``).
        device: ``"auto"`` (default: CUDA when available), ``"cpu"``, ``"cuda"``.
    """

    def __init__(self, model: Any, output_names: Sequence[str] | None = None,
                 input_names: Sequence[str] = ("image",), device: str = "auto") -> None:
        try:
            import torch
        except ImportError as exc:  # pragma: no cover - depends on the install
            raise InputError("torch is not installed: pip install 'trackkit[torch]'", field="model") from exc
        self._torch = torch
        if device == "auto":
            device = "cuda" if torch.cuda.is_available() else "cpu"
        self.device = torch.device(device)
        self.path: Path | None = None
        if isinstance(model, (str, Path)):
            self.path = Path(model)
            model = self._load(self.path)
        if not callable(model):
            raise InputError(f"not a torch module: {type(model).__name__}", path=self.path, field="model")
        if hasattr(model, "to"):
            model = model.to(self.device)
        if hasattr(model, "eval"):
            try:
                model.eval()
            except NotImplementedError:  # torch.export modules refuse .eval(); they are in eval mode
                pass
        self.model = model
        self.input_names = list(input_names)
        self.output_names = list(output_names or [])

    def _load(self, path: Path):
        torch = self._torch
        if not path.exists():
            raise InputError("model file not found", path=path, field="model")
        if path.suffix.lower() == ".pt2":
            try:
                return torch.export.load(str(path)).module()
            except Exception as exc:
                raise InputError(f"cannot load torch.export program: {exc}", path=path, field="model") from exc
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", DeprecationWarning)  # torch 2.13 deprecates jit
                return torch.jit.load(str(path), map_location=self.device)
        except (RuntimeError, ValueError):
            pass  # not a TorchScript archive: see what the restricted loader finds
        try:
            # weights_only: the restricted unpickler (tensors, dicts, numbers), which runs no code
            obj = torch.load(str(path), map_location=self.device, weights_only=True)
        except OSError as exc:
            raise InputError(f"cannot read the model file: {exc.strerror or exc}", path=path, field="model") from None
        except _NOT_A_WEIGHTS_FILE as exc:
            raise InputError(
                "not a TorchScript (.pt/.ts via torch.jit.save) or torch.export (.pt2) archive; if it is a "
                "pickled nn.Module, trackkit refuses it because unpickling a module runs arbitrary code: "
                "re-save it with torch.jit.save(torch.jit.trace(model, example)) or torch.export.save "
                f"({type(exc).__name__})", path=path, field="model") from None
        if isinstance(obj, Mapping):
            raise InputError("file holds a state_dict, not a module: build the nn.Module and pass it "
                             "(TorchRuntime(model)) or save it with torch.jit.save", path=path, field="model")
        raise InputError(f"file holds a {type(obj).__name__}, not a model", path=path, field="model")

    def run(self, inputs: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        torch = self._torch
        missing = [n for n in self.input_names if n not in inputs]
        if missing:
            raise InputError(f"model input(s) {missing} not given (have {sorted(inputs)})",
                             path=self.path, field="inputs")
        args = [torch.from_numpy(np.ascontiguousarray(inputs[n])).to(self.device) for n in self.input_names]
        with torch.inference_mode():
            out = self.model(*args)
        if isinstance(out, Mapping):
            named = dict(out)
        elif isinstance(out, (tuple, list)):
            if len(self.output_names) != len(out):
                raise InputError(f"model returned {len(out)} outputs; give output_names for them "
                                 f"(have {self.output_names})", path=self.path, field="output_names")
            named = dict(zip(self.output_names, out))
        else:
            named = {(self.output_names[0] if self.output_names else "output"): out}
        if not self.output_names:
            self.output_names = list(named)
        return {k: v.detach().float().cpu().numpy() for k, v in named.items()}


def load_runtime(model: Any, *, device: str = "auto", output_names: Sequence[str] | None = None,
                 input_names: Sequence[str] | None = None) -> Runtime:
    """Open ``model`` with the runtime its suffix names (or wrap a torch module / a runtime).

    ``device``: ``auto`` (default: a GPU when the runtime has one), ``cpu``, ``gpu``/``cuda``.
    """
    if hasattr(model, "run") and hasattr(model, "output_names"):
        return model  # already a runtime
    if isinstance(model, (str, Path)):
        suffix = Path(model).suffix.lower()
        if suffix in ONNX_SUFFIXES:
            return OnnxRuntime(model, device="gpu" if device == "cuda" else device)
        if suffix in TORCH_SUFFIXES:
            return TorchRuntime(model, output_names=output_names,
                                input_names=tuple(input_names or ("image",)),
                                device="cuda" if device == "gpu" else device)
        raise InputError(f"unknown model suffix {suffix!r}: use .onnx (onnxruntime) or "
                         f"{'/'.join(TORCH_SUFFIXES)} (torch)", path=model, field="model")
    return TorchRuntime(model, output_names=output_names, input_names=tuple(input_names or ("image",)),
                        device="cuda" if device == "gpu" else device)
