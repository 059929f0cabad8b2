"""Tiny CenterNet-contract models whose outputs encode known objects, and a synthetic video for them.

Each object is painted into the frame as a box whose pixels carry its own description: red =
``w/2``, green = ``h/2`` (pixels), blue = a diamond ``255 * (1 - (|dx|/(w/2) + |dy|/(h/2))/2)`` that
peaks at the box centre. The "network" (the same few ops as an ONNX graph and as a torch
module) average-pools by the stride, so

* ``hm`` = ``(blue - 0.5) * 20`` logits peak at the object's centre cell,
* ``wh`` = ``(red, green) * 510 / stride`` is the box size in stride units,
* ``reg`` = 0.5: centres are put on cell centres (``stride * i + stride / 2``),

and a correct decoder returns exactly the painted boxes. Image sizes are multiples of the stride.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

STRIDE = 4


@dataclass(frozen=True)
class Obj:
    """An object moving linearly: centre ``(cx, cy)`` at frame 1, velocity in pixels/frame."""

    oid: int
    cx: int
    cy: int
    w: int
    h: int
    vx: int = 0
    vy: int = 0

    def box(self, frame: int) -> np.ndarray:
        cx = self.cx + self.vx * (frame - 1)
        cy = self.cy + self.vy * (frame - 1)
        return np.array([cx - self.w / 2, cy - self.h / 2, cx + self.w / 2, cy + self.h / 2], dtype=np.float64)


# three objects in separate lanes of a 160 x 256 frame; centres on stride-cell centres, moving by
# multiples of the stride so every frame keeps them there
SCENE = (
    Obj(1, 30, 30, 24, 40, vx=4),
    Obj(2, 226, 82, 32, 48, vx=-4),
    Obj(3, 62, 130, 40, 24, vx=8),
)
FRAME_HW = (160, 256)
N_FRAMES = 20


def paint(image: np.ndarray, box: np.ndarray) -> None:
    """Paint one encoded object (BGR order) into ``image`` in place."""
    x1, y1, x2, y2 = (round(v) for v in box)
    w, h = x2 - x1, y2 - y1
    cx, cy = (x1 + x2) / 2, (y1 + y2) / 2
    ys, xs = np.mgrid[y1:y2, x1:x2]
    d = (np.abs(xs + 0.5 - cx) / (w / 2) + np.abs(ys + 0.5 - cy) / (h / 2)) / 2
    image[y1:y2, x1:x2, 0] = np.clip(np.round(255 * (1 - d)), 0, 255).astype(np.uint8)  # blue
    image[y1:y2, x1:x2, 1] = h // 2                                                     # green
    image[y1:y2, x1:x2, 2] = w // 2                                                     # red


def render_frame(frame: int, scene=SCENE, hw=FRAME_HW) -> np.ndarray:
    img = np.zeros((*hw, 3), dtype=np.uint8)
    for o in scene:
        paint(img, o.box(frame))
    return img


def gt_boxes(frame: int, scene=SCENE) -> tuple[np.ndarray, np.ndarray]:
    return np.array([o.oid for o in scene]), np.stack([o.box(frame) for o in scene])


def write_video(path: Path, n_frames: int = N_FRAMES) -> Path:
    import cv2

    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), 10, (FRAME_HW[1], FRAME_HW[0]))
    assert w.isOpened()
    for f in range(1, n_frames + 1):
        w.write(render_frame(f))
    w.release()
    return path


def write_frames_dir(directory: Path, n_frames: int = N_FRAMES) -> Path:
    import cv2

    directory.mkdir(parents=True, exist_ok=True)
    for f in range(1, n_frames + 1):
        cv2.imwrite(str(directory / f"{f:06d}.png"), render_frame(f))
    return directory


def write_gt(path: Path, n_frames: int = N_FRAMES) -> Path:
    """MOTChallenge gt rows ``frame,id,x,y,w,h,1,1,1`` for the scene."""
    lines = []
    for f in range(1, n_frames + 1):
        for o in SCENE:
            b = o.box(f)
            lines.append(f"{f},{o.oid},{b[0]:.1f},{b[1]:.1f},{b[2] - b[0]:.1f},{b[3] - b[1]:.1f},1,1,1\n")
    path.write_text("".join(lines))
    return path


def onnx_centernet(path: Path, hw: tuple[int, int] = FRAME_HW, with_id: bool = False) -> Path:
    """Write the encoding network as an ONNX graph (opset 13) with input ``image`` (1, 3, H, W)."""
    import onnx
    from onnx import TensorProto, helper

    H, W = hw
    h, w = H // STRIDE, W // STRIDE
    c = helper.make_tensor
    inits = [
        c("k20", TensorProto.FLOAT, [], [20.0]),
        c("half", TensorProto.FLOAT, [], [0.5]),
        c("wh_scale", TensorProto.FLOAT, [], [510.0 / STRIDE]),
        c("zero", TensorProto.FLOAT, [], [0.0]),
        c("s0", TensorProto.INT64, [1], [0]), c("s2", TensorProto.INT64, [1], [2]),
        c("s3", TensorProto.INT64, [1], [3]), c("ax1", TensorProto.INT64, [1], [1]),
    ]
    nodes = [
        helper.make_node("AveragePool", ["image"], ["pooled"], kernel_shape=[STRIDE, STRIDE],
                         strides=[STRIDE, STRIDE]),
        helper.make_node("Slice", ["pooled", "s2", "s3", "ax1"], ["blue"]),   # RGB input: blue is channel 2
        helper.make_node("Sub", ["blue", "half"], ["blue_c"]),
        helper.make_node("Mul", ["blue_c", "k20"], ["hm"]),
        helper.make_node("Slice", ["pooled", "s0", "s2", "ax1"], ["rg"]),
        helper.make_node("Mul", ["rg", "wh_scale"], ["wh"]),
        helper.make_node("Mul", ["rg", "zero"], ["rg0"]),
        helper.make_node("Add", ["rg0", "half"], ["reg"]),
    ]
    outputs = [helper.make_tensor_value_info("hm", TensorProto.FLOAT, [1, 1, h, w]),
               helper.make_tensor_value_info("wh", TensorProto.FLOAT, [1, 2, h, w]),
               helper.make_tensor_value_info("reg", TensorProto.FLOAT, [1, 2, h, w])]
    if with_id:
        nodes.append(helper.make_node("Identity", ["pooled"], ["id"]))
        outputs.append(helper.make_tensor_value_info("id", TensorProto.FLOAT, [1, 3, h, w]))
    graph = helper.make_graph(nodes, "encoded_centernet",
                              [helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, H, W])],
                              outputs, inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


def torch_centernet_module():
    """The same network as a torch ``nn.Module`` returning ``(hm, wh, reg)``.

    The class is made a module global so ``torch.save(module)`` can pickle it.
    """
    import torch
    import torch.nn.functional as F

    if "EncodedCenterNet" not in globals():
        class EncodedCenterNet(torch.nn.Module):
            def forward(self, image: torch.Tensor):
                pooled = F.avg_pool2d(image, STRIDE, STRIDE)
                hm = (pooled[:, 2:3] - 0.5) * 20.0
                rg = pooled[:, 0:2]
                return hm, rg * (510.0 / STRIDE), rg * 0.0 + 0.5

        EncodedCenterNet.__qualname__ = "EncodedCenterNet"
        globals()["EncodedCenterNet"] = EncodedCenterNet
    return globals()["EncodedCenterNet"]()
