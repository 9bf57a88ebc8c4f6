"""Converts a BVH capture with Blender: imports it, then writes it as GLB and as FBX.

Usage: blender --background --factory-startup --python blender_convert.py -- IN.bvh OUT_STEM

Writes OUT_STEM.glb and OUT_STEM.fbx (the armature and its animation, no mesh), as a user
moving a capture through Blender would. Blender keeps the BVH's units (one Blender unit per
file unit) and turns its Y up into Blender's Z up; both exporters turn it back to Y up.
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
bpy.ops.import_anim.bvh(filepath=source, update_scene_fps=True, update_scene_duration=True)
bpy.ops.export_scene.fbx(filepath=stem + ".fbx", object_types={"ARMATURE"}, bake_anim=True)
armature = next(o for o in bpy.context.scene.objects if o.type == "ARMATURE")
bpy.context.view_layer.objects.active = armature
bpy.ops.object.mode_set(mode="EDIT")
bones = armature.data.edit_bones
for bone in [b for b in bones if not b.children]:
    end = bones.new(bone.name + "_end")
    end.head = bone.tail
    end.tail = bone.tail + (bone.tail - bone.head) * 0.25
    end.parent = bone
bpy.ops.object.mode_set(mode="OBJECT")
bpy.ops.export_scene.gltf(filepath=stem + ".glb", export_format="GLB", export_animations=True)
print("CONVERTED")
