"""Converts a BVH capture with Blender: imports it, then writes it as GLB and as FBX.

Usage: blender --background --factory-startup --python blender_convert.py -- IN.bvh OUT_STEM [FRAMES]

Writes OUT_STEM.glb and OUT_STEM.fbx (the armature, its animation and a small skinned mesh), as a user
moving a capture through Blender would: the BVH's centimetres imported as metres (scale
0.01), its Y up turned into Blender's Z up; the GLB is in metres and the FBX in
centimetres, both Y up again.
The BVH's end sites are the tails of Blender's leaf bones, which the FBX exporter writes as
`NAME_end` leaf bones and the glTF exporter drops; so before the GLB is written each leaf
bone gets a `NAME_end` child at its tail, as the FBX exporter does.
"""

import builtins
import sys

import bpy

# Debian's Blender 3.4 runs on Python 3.11, where its BVH importer's `open(path, "rU")`
# fails ("U" was removed from Python's modes): drop the "U".
_open = builtins.open


def _open_without_u(file, mode="r", *args, **kwargs):
    return _open(file, mode.replace("U", ""), *args, **kwargs)


builtins.open = _open_without_u

args = sys.argv[sys.argv.index("--") + 1 :]
source, stem = args[0], args[1]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_anim.bvh(
    filepath=source, global_scale=0.01, update_scene_fps=True, update_scene_duration=True
)
# Only the first FRAMES frames: the scene's range, which both exporters then take.
trimmed = len(args) > 2
if trimmed:
    bpy.context.scene.frame_end = bpy.context.scene.frame_start + int(args[2]) - 1
# A small mesh skinned to every bone, as a character would be: FBX keeps the rest pose only
# as the bind pose of a skinned mesh (a bare armature's models hold the current frame's pose).
armature = next(o for o in bpy.context.scene.objects if o.type == "ARMATURE")
mesh = bpy.data.meshes.new("body")
mesh.from_pydata([(0, 0, 0), (0.1, 0, 0), (0, 0.1, 0)], [], [(0, 1, 2)])
body = bpy.data.objects.new("body", mesh)
bpy.context.scene.collection.objects.link(body)
body.parent = armature
for bone in armature.data.bones:
    body.vertex_groups.new(name=bone.name).add([0, 1, 2], 1.0 / len(armature.data.bones), "REPLACE")
body.modifiers.new("armature", "ARMATURE").object = armature
# Every frame keyed as it is (the exporter's default simplification drops keys within a
# tolerance).
bpy.ops.export_scene.fbx(
    filepath=stem + ".fbx",
    object_types={"ARMATURE", "MESH"},
    bake_anim=True,
    bake_anim_simplify_factor=0.0,
    bake_anim_use_all_actions=not trimmed,
    bake_anim_use_nla_strips=not trimmed,
)
bpy.context.view_layer.objects.active = armature
bpy.ops.object.mode_set(mode="EDIT")
bones = armature.data.edit_bones
for bone in [b for b in bones if not b.children]:
    end = bones.new(bone.name + "_end")
    end.head = bone.tail
    end.tail = bone.tail + (bone.tail - bone.head) * 0.25
    end.parent = bone
bpy.ops.object.mode_set(mode="OBJECT")
bpy.ops.export_scene.gltf(
    filepath=stem + ".glb",
    export_format="GLB",
    export_animations=True,
    export_frame_range=trimmed,
)
print("CONVERTED")
