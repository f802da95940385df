"""Import a BVH or glTF binary file in Blender (``bpy``) and print its joint positions as JSON, in
the file's axes.

Run with a Python that has Blender's ``bpy`` module (``pip install bpy`` in a venv of its own; it
is about 1 GB, so it is not a project dependency), not with motionviewer's::

    /path/to/bpy-venv/bin/python scripts/blender_positions.py walk.bvh [frame ...]
    /path/to/bpy-venv/bin/python scripts/blender_positions.py walk.glb FPS [frame ...]

(A glTF animation is in seconds; Blender turns it into frames at the scene's rate, so the file's
frame rate is given.)

Prints ``{"fps", "n_frames", "joints": {name: [[x, y, z] per frame asked]}}``: each joint's
position is the world-space head of Blender's bone of that name, converted back from Blender's Z-up
axes to the BVH file's Y-up ones, in the file's units. ``tests/test_blender.py`` compares these
with motionviewer's own joint positions, to show that Blender reads motionviewer's BVH files
as motionviewer means them.
"""

import json
import sys

import bpy  # Blender's module: only this script imports it


def main(path, frames, fps=None):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    if path.lower().endswith(".glb"):
        bpy.context.scene.render.fps, bpy.context.scene.render.fps_base = int(round(fps)), round(fps) / fps
        bpy.ops.import_scene.gltf(filepath=path)  # Blender's own glTF importer, its defaults
    else:
        bpy.ops.import_anim.bvh(filepath=path, global_scale=1.0, frame_start=0, use_fps_scale=False,
                                update_scene_fps=True, update_scene_duration=True, rotate_mode="NATIVE",
                                axis_forward="-Z", axis_up="Y")
    arm = next(o for o in bpy.context.scene.objects if o.type == "ARMATURE")
    scene = bpy.context.scene
    action = arm.animation_data.action
    first, last = (int(round(v)) for v in action.frame_range)
    # the file's frame i is Blender's frame first + i (Blender starts the action at frame 1 at least)
    frames = frames or list(range(last - first + 1))
    out = {name.name: [] for name in arm.pose.bones}
    for f in frames:
        scene.frame_set(first + f)
        for pb in arm.pose.bones:
            x, y, z = arm.matrix_world @ pb.head
            out[pb.name].append([x, z, -y])  # Blender (x, -z_bvh, y_bvh) back to BVH (x, y, z)
    fps = scene.render.fps / scene.render.fps_base
    print(json.dumps({"fps": fps, "n_frames": last - first + 1, "first_frame": first, "frames": frames,
                      "joints": out}))


if __name__ == "__main__":
    if sys.argv[1].lower().endswith(".glb"):
        main(sys.argv[1], [int(a) for a in sys.argv[3:]], float(sys.argv[2]))
    else:
        main(sys.argv[1], [int(a) for a in sys.argv[2:]])
