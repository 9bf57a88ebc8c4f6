"""Imports a glTF/GLB take in Blender and prints every bone's head, per frame, as JSON.

Usage: blender --background --factory-startup --python blender_glb_joints.py -- TAKE.glb FPS

Blender's importer turns glTF's +Y up into its own +Z up; the positions printed are turned
back into glTF's frame (metres, +Y up), so they compare with the file's own forward
kinematics. Prints one line `JOINTS {"names": [...], "frames": [[[x, y, z], ...], ...]}`.
"""

import json
import sys

import bpy

args = sys.argv[sys.argv.index("--") + 1 :]
path, fps = args[0], int(args[1])
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.context.scene.render.fps = fps
bpy.context.scene.render.fps_base = 1.0
bpy.ops.import_scene.gltf(filepath=path)
armatures = [o for o in bpy.context.scene.objects if o.type == "ARMATURE"]
if len(armatures) != 1:
    sys.exit(f"{path}: {len(armatures)} armatures imported, expected 1")
arm = armatures[0]
action = arm.animation_data.action if arm.animation_data else None
if action is None:
    sys.exit(f"{path}: the armature has no animation")
first, last = (int(round(f)) for f in action.frame_range)
names = [b.name for b in arm.pose.bones]
frames = []
for frame in range(first, last + 1):
    bpy.context.scene.frame_set(frame)
    world = arm.matrix_world
    row = []
    for bone in arm.pose.bones:
        p = world @ bone.head
        row.append([p.x, p.z, -p.y])
    frames.append(row)
print("JOINTS " + json.dumps({"names": names, "first": first, "frames": frames}))
