"""Render a still of a model at a keyframe (headless).

    MUJOCO_GL=egl python docs/render_still.py models/tensegrity_simulator_scene.xml still.png \
        [--camera track|side] [--key equilibrium]
"""

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import imageio.v3 as iio  # noqa: E402
import mujoco  # noqa: E402

parser = argparse.ArgumentParser()
parser.add_argument("model")
parser.add_argument("output")
parser.add_argument("--camera", default="track")
parser.add_argument("--key", default="equilibrium")
parser.add_argument("--size", type=int, nargs=2, default=(960, 720), metavar=("W", "H"))
args = parser.parse_args()

model = mujoco.MjModel.from_xml_path(args.model)
data = mujoco.MjData(model)
mujoco.mj_resetDataKeyframe(model, data, model.key(args.key).id)
mujoco.mj_forward(model, data)
with mujoco.Renderer(model, args.size[1], args.size[0]) as renderer:
    renderer.update_scene(data, camera=args.camera)
    iio.imwrite(args.output, renderer.render())
print(f"wrote {args.output}")
