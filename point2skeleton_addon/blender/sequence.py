"""Skeletonize Poses: one skeleton across poses (``core.sequence``) as Blender data.

The poses come from several selected meshes (in name order), one mesh's shape keys (Basis
first, in their order), or one mesh whose Mesh Sequence Cache / Mesh Cache modifier or animated
shape keys change it over the scene's frame range (the depsgraph evaluated per frame). The
result is ``<name>_skeleton`` with one shape key per pose keyed over the frames (pose ``p`` at
``frame_start + p`` for meshes and shape keys, at its own frame for an animated source) and,
with Armature, ``<name>_rig`` (one keyframe per pose and bone) skinning ``<name>_rigged``, a copy
of the reference mesh at rest in the reference pose. ``name`` is the reference object's (or the
one object's) name; a new run replaces the results of the last one for that name.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import bpy
import numpy as np
from mathutils import Matrix, Quaternion

from ..core.errors import DependencyError, InputError
from . import properties
from .context import scene_of, view_layer_of
from .geometry import mesh_data, mesh_triangles, new_mesh, world_geometry
from .jobs import Job, JobOperator, Progress, Report, within
from .objects import COLLECTION, armature_object, collection, remove_objects, skeleton_object
from .operators import refuse
from .run import LOADING, engine_loaded, wait_for_preload

if TYPE_CHECKING:
    from ..core.sequence import SequenceRig, SkeletalSequence

SEQUENCE = "p2s_sequence"  # custom property naming the source on every object a run makes
CACHE_MODIFIERS = {"MESH_SEQUENCE_CACHE", "MESH_CACHE"}
READ_SHARE = 0.2  # the share of an animated source's job spent reading its frames


@dataclass
class Poses:
    """What Skeletonize Poses reads: ``vertices`` world-space ``(M, 3)`` per pose, the shared
    triangles, one frame and label per pose, the source ``name``, the objects read, the
    ``reference`` pose asked for (None: the options decide) and ``rest``, the object whose mesh
    the rigged copy starts from."""

    name: str
    vertices: list[np.ndarray]
    triangles: np.ndarray
    frames: list[int]
    labels: list[str]
    objects: list[bpy.types.Object]
    reference: int | None
    rest: bpy.types.Object


def _animated(obj: bpy.types.Object) -> bool:
    """Whether a mesh changes over the frames: a mesh-cache modifier or animated shape keys."""
    if any(m.type in CACHE_MODIFIERS for m in obj.modifiers):
        return True
    keys = mesh_data(obj).shape_keys
    return keys is not None and keys.animation_data is not None and keys.animation_data.action is not None


def collect_poses(
    context: bpy.types.Context, objects: list[bpy.types.Object], active: bpy.types.Object | None, frame_step: int = 1
) -> Poses:
    """The poses of the selection (``read_poses``, its frames read at once)."""
    poses, reader = read_poses(context, objects, active, frame_step)
    for _ in reader:
        pass
    return poses


def _read_frames(obj: bpy.types.Object, poses: Poses) -> Iterator[tuple[str, float]]:
    """Read an animated mesh's frames into ``poses`` one per step (the depsgraph evaluated at
    each), yielding before each its label and the share read; the scene goes back to its frame
    when the reading ends, or is closed (Esc)."""
    scene = scene_of(bpy.context)
    current = scene.frame_current
    try:
        for i, f in enumerate(poses.frames):
            yield f"reading frame {f}", i / len(poses.frames)
            scene.frame_set(f)
            v, poses.triangles = world_geometry(obj, bpy.context.evaluated_depsgraph_get())
            poses.vertices.append(v)
    finally:
        scene.frame_set(current)


def _scaled(reader: Iterator[tuple[str, float]], share: float) -> Iterator[tuple[str, float]]:
    """``reader``'s steps with their shares scaled by ``share``; closing it closes ``reader``."""
    try:
        for label, done in reader:
            yield label, share * done
    finally:
        close = getattr(reader, "close", None)
        if close is not None:
            close()


def read_poses(
    context: bpy.types.Context, objects: list[bpy.types.Object], active: bpy.types.Object | None, frame_step: int = 1
) -> tuple[Poses, Iterator[tuple[str, float]]]:
    """The poses of the selection: two or more meshes (name order; the active one is the
    reference), or one mesh with a mesh cache or animated shape keys (the scene's frames, every
    ``frame_step``), or one mesh with shape keys; and the reader that fills an animated source's
    poses frame by frame (``_read_frames``; nothing to read otherwise).

    Raises:
        InputError: nothing selected, a selected object that is not a mesh (or was made by
            Skeletonize), one mesh with neither shape keys nor a cache.
    """
    from .run import unusable_reason

    if not objects:
        raise InputError("Select two or more meshes (the poses), or one mesh with shape keys or a mesh cache")
    for obj in objects:
        reason = "" if obj.type == "MESH" else f"'{obj.name}' is a {obj.type.lower()} object; select meshes"
        reason = reason or unusable_reason(obj)
        if reason:
            raise InputError(reason)
    scene = scene_of(context)
    if len(objects) > 1:
        ordered = sorted(objects, key=lambda o: o.name)
        depsgraph = context.evaluated_depsgraph_get()
        geometry = [world_geometry(o, depsgraph) for o in ordered]
        ref = ordered.index(active) if active in ordered else None
        rest = ordered[ref if ref is not None else 0]
        poses = Poses(
            rest.name,
            [v for v, _ in geometry],
            geometry[ref or 0][1],
            [scene.frame_start + i for i in range(len(ordered))],
            [o.name for o in ordered],
            ordered,
            ref,
            rest,
        )
        return poses, iter(())
    obj = objects[0]
    if _animated(obj):
        frames = list(range(scene.frame_start, scene.frame_end + 1, max(1, frame_step)))
        tris = np.empty((0, 3), dtype=np.int64)
        poses = Poses(obj.name, [], tris, frames, [f"frame {f}" for f in frames], [obj], None, obj)
        return poses, _read_frames(obj, poses)
    keys = mesh_data(obj).shape_keys
    if keys is None or len(keys.key_blocks) < 2:
        raise InputError(
            f"'{obj.name}' is one mesh without shape keys or a mesh cache: select two or more meshes (the poses), "
            "or one mesh with shape keys or an animated mesh cache"
        )
    m = np.array(obj.matrix_world, dtype=np.float64)
    vertices = []
    for kb in keys.key_blocks:
        co = np.empty(len(kb.data) * 3, dtype=np.float64)
        kb.data.foreach_get("co", co)
        vertices.append(co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3])
    labels = [kb.name for kb in keys.key_blocks]
    frames = [scene.frame_start + i for i in range(len(labels))]
    return Poses(obj.name, vertices, mesh_triangles(mesh_data(obj)), frames, labels, [obj], None, obj), iter(())


def remove_previous(name: str) -> None:
    """Remove what an earlier Skeletonize Poses made for ``name``: objects, their data and actions."""
    remove_objects([o for o in bpy.data.objects if o.get(SEQUENCE) == name])


def _key_pose_values(key: bpy.types.Key, frames: list[int]) -> None:
    """Key pose ``p``'s shape key at 1 on its frame and 0 on its neighbours' (so exactly one
    pose shows on each pose frame, and the frames between blend the two)."""
    blocks = list(key.key_blocks)[1:]
    for p, kb in enumerate(blocks):
        for q in (p - 1, p, p + 1):
            if 0 <= q < len(frames):
                kb.value = 1.0 if q == p else 0.0
                kb.keyframe_insert("value", frame=frames[q])


def skeleton_with_shape_keys(
    poses: Poses, seq: SkeletalSequence, scene: bpy.types.Scene, props: dict[str, Any]
) -> bpy.types.Object:
    """``<name>_skeleton`` in the reference pose (its ``radius``), a shape key per pose at
    ``seq.centers[p]``, keyed over ``poses.frames``."""
    obj = skeleton_object(poses.name, seq.pose(seq.reference), scene, props)
    obj.shape_key_add(name="Rest", from_mix=False)  # the reference pose; then a key per pose
    for p, label in enumerate(poses.labels):
        kb = obj.shape_key_add(name=label, from_mix=False)
        kb.slider_max = 1.0
        kb.data.foreach_set("co", seq.centers[p].astype(np.float32).ravel())
    key = mesh_data(obj).shape_keys
    if key is not None:  # just made
        _key_pose_values(key, poses.frames)
    return obj


def _rigged_copy(poses: Poses, rest: np.ndarray, coll: bpy.types.Collection) -> bpy.types.Object:
    """``<name>_rigged``: the reference mesh (a copy of its data, without shape keys or
    modifiers; rebuilt from the triangles where modifiers changed its vertices) at ``rest``."""
    source = mesh_data(poses.rest)
    if len(source.vertices) == len(rest):
        mesh = source.copy()
        mesh.name = f"{poses.name}_rigged"
    else:
        mesh = new_mesh(f"{poses.name}_rigged", rest, faces=poses.triangles)
    obj = bpy.data.objects.new(f"{poses.name}_rigged", mesh)
    coll.objects.link(obj)
    if mesh.shape_keys is not None:
        obj.shape_key_clear()
    mesh.vertices.foreach_set("co", rest.astype(np.float32).ravel())
    mesh.update()
    return obj


def _armature(name: str, rig: SequenceRig, coll: bpy.types.Collection) -> bpy.types.Object:
    """An armature with the rig's bones at rest, parented as in the rig and never connected (a
    child's rigid transform moves its head apart from its parent's tail)."""
    obj, names = armature_object(name, coll, rig.heads, rig.tails, list(rig.names), rig.parents, connect=False)
    obj["p2s_bones"] = names
    return obj


def _key_bones(armature: bpy.types.Object, rig: SequenceRig, frames: list[int]) -> None:
    """One location and rotation keyframe per bone and pose: bone ``b``'s pose matrix in pose
    ``p`` is ``transforms[p, b]`` times its rest matrix, written as Blender's local basis
    (rest^-1 parent_transform^-1 transform rest)."""
    names = list(armature["p2s_bones"])
    data = armature.data
    if not isinstance(data, bpy.types.Armature):
        raise InputError(f"'{armature.name}' is not an armature")
    rest = np.array([np.array(data.bones[n].matrix_local) for n in names])  # (B, 4, 4)
    t = rig.transforms
    parent_t = np.where((rig.parents < 0)[None, :, None, None], np.eye(4), t[:, np.maximum(rig.parents, 0)])
    basis = np.linalg.inv(rest)[None] @ np.linalg.inv(parent_t) @ t @ rest[None]  # (P, B, 4, 4)
    pose = armature.pose
    if pose is None:
        raise InputError(f"'{armature.name}' has no pose")
    previous: list[Quaternion | None] = [None] * len(names)
    for p, frame in enumerate(frames):
        for b, name in enumerate(names):
            pb = pose.bones[name]
            pb.rotation_mode = "QUATERNION"
            loc, rot, _ = Matrix(basis[p, b].tolist()).decompose()
            prev = previous[b]
            if prev is not None:
                rot.make_compatible(prev)  # no flip between frames
            previous[b] = rot
            pb.location, pb.rotation_quaternion = loc, rot
            pb.keyframe_insert("location", frame=frame, group=name)
            pb.keyframe_insert("rotation_quaternion", frame=frame, group=name)


def write_weights(obj: bpy.types.Object, names: list[str], weights: np.ndarray) -> None:
    """One vertex group per bone with the rig's weights as they are (not quantized): a group
    stores float32, so the vertices of one float32 weight are added in one call."""
    w32 = np.asarray(weights, np.float32)
    for b, name in enumerate(names):
        group = obj.vertex_groups.new(name=name)
        col = w32[:, b]
        members = np.flatnonzero(col > 0)
        by_weight = members[np.argsort(col[members], kind="stable")]  # ascending indices within one weight
        values, starts = np.unique(col[by_weight], return_index=True)
        bounds = np.append(starts, len(by_weight)).tolist()  # a bone without weights: no call
        for k, value in enumerate(values.tolist()):
            group.add(by_weight[bounds[k] : bounds[k + 1]].tolist(), value, "REPLACE")


def build_objects(context: bpy.types.Context, poses: Poses, seq: SkeletalSequence) -> list[bpy.types.Object]:
    """The skeleton (and with a rig the armature and the rigged copy) of a computed sequence,
    replacing the previous run's for ``poses.name``. Nothing is left behind on failure."""
    remove_previous(poses.name)
    scene = scene_of(context)
    props = {"p2s_source": poses.name, SEQUENCE: poses.name, "p2s_poses": poses.labels}
    made: list[bpy.types.Object] = []
    try:
        skel = skeleton_with_shape_keys(poses, seq, scene, props)
        made.append(skel)
        skel["p2s_reference"] = seq.reference
        if seq.rig is not None:
            coll = collection(COLLECTION, scene)
            armature = _armature(f"{poses.name}_rig", seq.rig, coll)
            made.append(armature)
            target = _rigged_copy(poses, poses.vertices[seq.reference], coll)
            made.append(target)
            for obj in (armature, target):
                for k, v in props.items():
                    obj[k] = v
            names = list(armature["p2s_bones"])
            write_weights(target, names, seq.rig.weights)
            mod = target.modifiers.new("Armature", "ARMATURE")
            if isinstance(mod, bpy.types.ArmatureModifier):
                mod.object = armature
            _key_bones(armature, seq.rig, poses.frames)
        scene.frame_set(scene.frame_current)
    except Exception:
        remove_objects(reversed(made))
        raise
    return made


def poses_job(
    context: bpy.types.Context,
    objects: list[bpy.types.Object],
    active: bpy.types.Object | None,
    options: Any,
    report: Report,
) -> Job[SkeletalSequence]:
    """Skeletonize Poses as a ``Job`` with the operator's settings (``options``) and the panel's
    Skeletonize settings: the poses are read now (an animated source's frames one by one on
    the main thread, the job's ``read`` steps), the sequence is computed in the worker
    (``core.sequence.skeletonize_sequence``) and its objects are built on the main thread.

    Raises:
        InputError: a bad selection or bad settings, before anything is computed.
    """
    poses, reader = read_poses(context, objects, active, int(options.frame_step))
    read_share = 0.0 if poses.vertices else READ_SHARE  # an animated source's frames are read first
    seq_options = properties.sequence_options(options, poses.reference)
    skel_options = properties.core_options(properties.scene_settings(context))

    def compute(progress: Progress) -> SkeletalSequence:
        if not engine_loaded():
            progress(LOADING, read_share)
        wait_for_preload()
        try:
            import trimesh

            from ..core.rig import RigOptions
            from ..core.sequence import skeletonize_sequence
        except ImportError as e:
            raise DependencyError(f"cannot import the skeletonization engine (trimesh or manifold3d): {e}") from e
        meshes = [trimesh.Trimesh(v, poses.triangles, process=False) for v in poses.vertices]
        span = within(progress, read_share, 0.95)
        seq = skeletonize_sequence(meshes, seq_options, skel_options, RigOptions(), progress=span)
        progress("writing the skeleton and the rig", 0.95)
        return seq

    def write(context: bpy.types.Context, seq: SkeletalSequence) -> set[str]:
        made = build_objects(context, poses, seq)
        for obj in context.selected_objects:
            obj.select_set(False)
        for obj in made:
            obj.select_set(True)
        view_layer_of(context).objects.active = made[0]
        rig = f"; {len(seq.rig.names)} bones" if seq.rig is not None else ""
        report({"INFO"}, f"'{made[0].name}': {seq.poses} poses, {seq.centers.shape[1]} spheres{rig}")
        return {"FINISHED"}

    return Job(f"Skeletonizing {len(poses.labels)} poses", compute, write, _scaled(reader, read_share))


class P2S_OT_skeletonize_poses(JobOperator, bpy.types.Operator):
    """One skeleton across poses (several meshes, one mesh's shape keys or its cache over the frames): a shape key per pose, and with Armature a rig keyed per pose"""  # noqa: E501 (Blender's tooltip)

    bl_idname = "point2skeleton.skeletonize_poses"
    bl_label = "Skeletonize Poses"
    bl_options = {"REGISTER", "UNDO"}
    # __annotations__: properties.sequence_annotations(), set by register()

    if TYPE_CHECKING:  # the settings are generated, so the type checker cannot know their names

        def __getattr__(self, name: str) -> Any: ...

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        if context.mode != "OBJECT":
            return refuse(cls, "Switch to Object Mode")
        if not context.selected_objects:
            return refuse(cls, "Select the pose meshes, or one mesh with shape keys or a mesh cache")
        return True

    def job(self, context: bpy.types.Context) -> Job[Any]:
        return poses_job(context, list(context.selected_objects), context.active_object, self, self.report)


def menu_func(self: bpy.types.Menu, context: bpy.types.Context) -> None:
    """The Object menu's Skeletonize Poses entry."""
    if self.layout is not None:
        self.layout.operator(P2S_OT_skeletonize_poses.bl_idname, icon="ARMATURE_DATA")
