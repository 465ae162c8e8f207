"""The scene for both engines: a table (the plane z = 0) and one grasp object.

Drake (`add_object_to_plant`, `add_table_to_plant`) and MuJoCo
(`add_object_to_mjspec`, `add_table_to_mjspec`) get the same `ObjectModel`
(`coorgrasp_drake.models.objects`): one free body whose frame is the object
frame O, so a pose [x y z qw qx qy qz] means X_WO in both (MuJoCo's free-joint
qpos is exactly that vector). Pose helpers place the object on the table and
apply the reference's position perturbations (2 cm along 8 world directions).

MuJoCo follows the reference (section 1.2): each convex piece is a visual mesh
geom (density 0, contype = conaffinity = 0, group 2) plus a collision mesh geom
(density rho, group 3); condim 4, friction [0.6, 0.02, 0.0001], default
solref / solimp; the table is a plane geom on the world body. Mesh files are
referenced by absolute path, so nothing is written anywhere.

Drake contact defaults (`ObjectContact`) were measured with `time_step` 2 ms,
gravity (0, 0, -10) on the object only, on the 12 dgn_subset grasp poses that
are statically stable (all but the milk carton, see below) plus a 6 x 6 x 12 cm
box, each dropped 1 cm (lowest point 1 cm above z = 0) onto the rigid table,
settled 0.5 s, then watched for 2 s. Drift = largest displacement of O over
those 2 s, sink = depth of the lowest point below z = 0 at the end, wall =
seconds per simulated second of the resting window on one core here. Entries
are max (median) over the 13 cases; 'topples' means the tall, narrow Lego
box (1 x 5.5 cm flat base, centre of mass 5 cm up) falls over:

===================  =======================  ==============  =============
setting              drift, mm                sink, mm        wall, s/s
===================  =======================  ==============  =============
lagged, E = 1e6      topples; others 0.81     0.44 (0.05)     0.15 (0.056)
lagged, E = 1e7      topples; others 0.26     0.07 (0.02)     0.11 (0.054)
lagged, E = 3e7      0.37 (0.04)              0.06 (0.006)    0.14 (0.050)
lagged, E = 1e8      0.58 (0.07)              0.02 (0.006)    0.11 (0.048)
sap, E = 1e6 / 1e7   topples; others 0.12     0.43 / 0.07     0.12 (0.055)
sap, E = 3e7         0.17 (0.00)              0.05 (0.007)    0.12 (0.050)
sap, E = 1e8         0.09 (0.00)              0.02 (0.007)    0.11 (0.053)
point, k = 2e4       0.76 (0.12)              0.21 (0.12)     0.05 (0.041)
MuJoCo (reference)   0.12 (0.02)              0.21 (0.13)     0.004 (0.002)
===================  =======================  ==============  =============

Hydroelastic: E = 3e7 Pa is the softest modulus at which every stable object
rests (< 0.5 mm) under both 'lagged' and 'sap', like in MuJoCo. Softer moduli
topple the Lego: a compliant Convex's pressure rises from 0 on the hull to E at
its centroid, so the table supports rocking with a stiffness ~ E / h
(h = centroid height), too weak below E ~ 3e7 for a narrow base. 1e8 creeps
more under 'lagged' (rolling of the lying cans) and stiffens the hand-object
contact for no gain; the wall time hardly depends on E. By estimate, a 1 cm
radius fingertip pressing 2 N sinks about 0.25 mm into a 6 cm box at 3e7
(1.4 mm at 1e6).
Hunt-Crossley d = 5 s/m: 20 s/m gave the same worst drift (median 0.03 mm
instead of 0.04) and 1 s/m more drift (at E <= 1e7); the lower value keeps
fingertip forces less velocity dependent (a 3 cm/s approach adds 15 %). SAP relaxation time 10 ms:
2 ms left more drift and 100 ms sank deeper (up to 0.04 mm more) at E <= 1e7.
Curved primitives (sphere, cylinder, capsule, ellipsoid) are tessellated with
an auto resolution hint of 0.1 x their smallest radius, for at most 0.1 s/s at
rest: at 0.5 x a lying cylinder (r = 3 cm) rolls 5-7 mm onto a facet; at
0.1 x it still rocks on the facets, within 1.5 mm under 'lagged' (within
0.3 mm, settling, under 'sap'). Boxes and convex pieces need no hint.

Point contact: Drake reports one contact point per geometry pair, so a convex
piece resting on its flat face rocks between vertices (|w| ~ 0.5 rad/s forever)
and walks; k = 2e4 N/m (series with the table: 1e4 N/m, 0.1 mm sink) with
d = 5 s/m and 'lagged' keeps that below 0.8 mm in 2 s; stiffer k, larger d
(which with 'lagged' can even let the object sink through) and 'sap' (up to
10 mm) were all worse. Primitives rest exactly. For fast runs that keep the
object still, prefer plant contact_model 'hydroelastic_with_fallback' with
model = 'hydroelastic' here and robot geometry that has only a contact
material: the object-table pair stays hydroelastic (0.05 s/s at rest), the
hand-object pairs fall back to point contact.

Data caveats: the dgn_subset milk carton pose stands on its 1 mm gable ridge
and falls over in every engine, MuJoCo included, without a hand; the plans'
poses leave the lowest vertex 0.1-3.7 mm below z = 0 (3.7 mm:
ddg_gd_box_poisson_020 pose000, 1.1 mm: the tetra pak). MuJoCo pushes the
object out gently (< 0.07 m/s, no hop); Drake hydroelastic at E = 3e7 throws it
up 1.7 mm at 0.2 m/s. Start Drake from `place_on_table(obj, pose)`, which is
where MuJoCo ends up.
"""

import dataclasses as dc
import math
import numbers

import mujoco
import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.geometry import (
    AddCompliantHydroelasticProperties,
    AddCompliantHydroelasticPropertiesForHalfSpace,
    AddContactMaterial,
    AddRigidHydroelasticProperties,
    Box,
    Capsule,
    Convex,
    Cylinder,
    Ellipsoid,
    GeometryId,
    HalfSpace,
    ProximityProperties,
    Sphere,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.plant import CoulombFriction, MultibodyPlant
from pydrake.multibody.tree import RigidBody, RotationalInertia, SpatialInertia

from coorgrasp_drake.exceptions import ConfigError, InvalidInput
from coorgrasp_drake.models.objects import ObjectModel, ObjectPiece

CONTACT_MODELS = ("hydroelastic", "point")
TABLE_NAME = "table"
AUTO_RESOLUTION_FACTOR = 0.1  # auto resolution hint / smallest radius of a curved primitive
TABLE_SLAB_THICKNESS = 0.05  # m, depth of a compliant table's pressure field
OBJECT_RGBA = np.array([0.85, 0.45, 0.15, 1.0])
TABLE_RGBA = np.array([0.55, 0.5, 0.45, 1.0])
MJ_VISUAL_GROUP = 2
MJ_COLLISION_GROUP = 3
MJ_CONDIM = 4
IDENTITY_POSE = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
IDENTITY_POSE.setflags(write=False)


@dc.dataclass
class ObjectContact:
    """Drake contact parameters of the object and the table (YAML-loadable, typed).

    Attributes:
        model: 'hydroelastic' (object compliant, table rigid unless
            `table_compliant`) or 'point' (contact material only). Use a plant
            contact_model of 'hydroelastic_with_fallback' (or 'hydroelastic')
            for the first, 'point' or 'hydroelastic_with_fallback' for the second.
        hydroelastic_modulus: E of the object's pressure field (and of a
            compliant table), Pa.
        hunt_crossley_dissipation: Hunt-Crossley d, s/m; used by the 'lagged',
            'similar' and TAMSI approximations.
        relaxation_time: linear dissipation time constant, s; used by 'sap'.
        resolution_hint: edge length of the tessellated compliant primitives
            (sphere, cylinder, capsule, ellipsoid), m; 0 = auto, 0.1 x the
            smallest radius (semi-axis). Boxes and convex pieces ignore it.
        point_stiffness: per-geometry point-contact stiffness, N/m; two
            geometries combine in series (object on table: half of it).
        friction: Coulomb coefficient, static = dynamic.
        table_compliant: give the table a compliant half-space (modulus E,
            slab TABLE_SLAB_THICKNESS) instead of a rigid one.
    """

    model: str = "hydroelastic"
    hydroelastic_modulus: float = 3.0e7
    hunt_crossley_dissipation: float = 5.0
    relaxation_time: float = 0.01
    resolution_hint: float = 0.0
    point_stiffness: float = 2.0e4
    friction: float = 0.6
    table_compliant: bool = False

    def validate(self) -> "ObjectContact":
        """Returns self, or raises ConfigError naming the bad field."""
        if self.model not in CONTACT_MODELS:
            raise ConfigError("contact.model", self.model,
                              f"use one of {', '.join(CONTACT_MODELS)}")
        for field, low in (("hydroelastic_modulus", 0.0), ("point_stiffness", 0.0),
                           ("hunt_crossley_dissipation", None), ("relaxation_time", None),
                           ("resolution_hint", None), ("friction", None)):
            value = getattr(self, field)
            ok = math.isfinite(value) and (value > low if low is not None else value >= 0)
            if not ok:
                bound = "> 0" if low is not None else ">= 0"
                raise ConfigError(f"contact.{field}", value, f"must be finite and {bound}")
        return self


def _proximity(contact: ObjectContact) -> ProximityProperties:
    """Contact material common to both models (in 'hydroelastic' the point stiffness
    serves pairs that fall back to point contact)."""
    properties = ProximityProperties()
    AddContactMaterial(dissipation=contact.hunt_crossley_dissipation,
                       point_stiffness=contact.point_stiffness,
                       friction=CoulombFriction(contact.friction, contact.friction),
                       properties=properties)
    properties.AddProperty("material", "relaxation_time", contact.relaxation_time)
    return properties


def _drake_shape(piece: ObjectPiece):
    s = piece.size
    if piece.shape == "convex":
        return Convex(piece.mesh_path, piece.scale)
    if piece.shape == "box":
        return Box(*s)
    if piece.shape == "sphere":
        return Sphere(s[0])
    if piece.shape == "ellipsoid":
        return Ellipsoid(*s)
    if piece.shape == "cylinder":
        return Cylinder(s[0], s[1])
    return Capsule(s[0], s[1])


def resolution_hint(piece: ObjectPiece, contact: ObjectContact) -> float:
    """The resolution hint of a compliant piece, m (`contact.resolution_hint` or auto)."""
    if contact.resolution_hint > 0:
        return contact.resolution_hint
    if piece.shape in ("sphere", "cylinder", "capsule"):
        return AUTO_RESOLUTION_FACTOR * piece.size[0]
    if piece.shape == "ellipsoid":
        return AUTO_RESOLUTION_FACTOR * min(piece.size)
    return 1.0  # box and convex: not tessellated, the value is ignored


def spatial_inertia(obj: ObjectModel) -> SpatialInertia:
    """M_OO_O: the object's spatial inertia about O, expressed in O (mass `obj.mass`)."""
    I_Cm = obj.I_Cm_O
    return SpatialInertia.MakeFromCentralInertia(obj.mass, obj.p_OCm, RotationalInertia(
        I_Cm[0, 0], I_Cm[1, 1], I_Cm[2, 2], I_Cm[0, 1], I_Cm[0, 2], I_Cm[1, 2]))


def add_object_to_plant(plant: MultibodyPlant, obj: ObjectModel,
                        contact: ObjectContact | None = None, name: str = "object"
                        ) -> RigidBody:
    """Adds the object as a free body `name` in its own model instance `name`.

    The body frame is O, with mass `obj.mass` and inertia `obj.I_Cm_O` about
    `obj.p_OCm`. Each piece gets a visual and a collision geometry named
    '<piece>_visual' / '<piece>_collision' (pieces: 'box', 'convex_piece_000', ...).
    Gravity is the plant's (the station disables it on the robot). Geometry is
    skipped on a plant without a SceneGraph.

    Raises:
        InvalidInput: the plant is finalized or `name` is taken.
        ConfigError: a bad `contact` field.
    """
    contact = (contact or ObjectContact()).validate()
    if plant.is_finalized():
        raise InvalidInput("add_object_to_plant needs an unfinalized plant; call it before "
                           "plant.Finalize()")
    if plant.HasModelInstanceNamed(name):
        raise InvalidInput(f"the plant already has a model instance named {name!r}; pass "
                           "another name= to add_object_to_plant")
    instance = plant.AddModelInstance(name)
    body = plant.AddRigidBody(name, instance, spatial_inertia(obj))
    if not plant.geometry_source_is_registered():
        return body
    for piece in obj.pieces:
        shape = _drake_shape(piece)
        plant.RegisterVisualGeometry(body, RigidTransform(), shape, f"{piece.name}_visual",
                                     OBJECT_RGBA)
        properties = _proximity(contact)
        if contact.model == "hydroelastic":
            AddCompliantHydroelasticProperties(resolution_hint(piece, contact),
                                               contact.hydroelastic_modulus, properties)
        plant.RegisterCollisionGeometry(body, RigidTransform(), shape,
                                        f"{piece.name}_collision", properties)
    return body


def add_table_to_plant(plant: MultibodyPlant, contact: ObjectContact | None = None
                       ) -> GeometryId | None:
    """Adds the table, the half-space z <= 0 welded to the world; returns its collision id.

    Rigid hydroelastic by default (compliant with `contact.table_compliant`),
    with the contact material of `contact`. A 2 x 2 m, 2 cm thick box below
    z = 0 is its visual. Returns None for a plant without a SceneGraph. The
    station must filter robot-table collisions (the reference's hand passes
    through the table).
    """
    contact = (contact or ObjectContact()).validate()
    if plant.is_finalized():
        raise InvalidInput("add_table_to_plant needs an unfinalized plant; call it before "
                           "plant.Finalize()")
    if not plant.geometry_source_is_registered():
        return None
    world = plant.world_body()
    plant.RegisterVisualGeometry(world, RigidTransform([0.0, 0.0, -0.01]), Box(2.0, 2.0, 0.02),
                                 f"{TABLE_NAME}_visual", TABLE_RGBA)
    properties = _proximity(contact)
    if contact.model == "hydroelastic":
        if contact.table_compliant:
            AddCompliantHydroelasticPropertiesForHalfSpace(
                TABLE_SLAB_THICKNESS, contact.hydroelastic_modulus, properties)
        else:
            AddRigidHydroelasticProperties(properties)
    return plant.RegisterCollisionGeometry(
        world, HalfSpace.MakePose([0.0, 0.0, 1.0], [0.0, 0.0, 0.0]), HalfSpace(),
        f"{TABLE_NAME}_collision", properties)


def object_geometry_ids(plant: MultibodyPlant, body: RigidBody) -> list[GeometryId]:
    """The object's collision geometries, in piece order (e.g. to read contact results)."""
    return list(plant.GetCollisionGeometriesForBody(body))


# -- MuJoCo -----------------------------------------------------------------------------
def _mj_geom_size(piece: ObjectPiece) -> list[float]:
    """MuJoCo's size vector: half lengths for boxes, half length for cylinder / capsule."""
    s = piece.size
    if piece.shape == "box":
        return [0.5 * s[0], 0.5 * s[1], 0.5 * s[2]]
    if piece.shape in ("cylinder", "capsule"):
        return [s[0], 0.5 * s[1], 0.0]
    if piece.shape == "sphere":
        return [s[0], 0.0, 0.0]
    return list(s)


_MJ_TYPES = {"box": mujoco.mjtGeom.mjGEOM_BOX, "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
             "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
             "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
             "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE}


def _mj_friction(obj: ObjectModel) -> list[float]:
    return [obj.friction, obj.torsional_friction, obj.rolling_friction]


def add_object_to_mjspec(spec: mujoco.MjSpec, obj: ObjectModel, name: str = "object",
                         pose=None):
    """Adds the object as body `name` with a free joint `name`_joint; returns the MjsBody.

    `pose` [x y z qw qx qy qz] (default the origin) is the body's reference
    pose, i.e. the free joint's qpos0. Mesh pieces become mesh assets
    '<name>_<piece>' with a visual geom '<name>_<piece>_visual' and a collision
    geom '<name>_<piece>'; a primitive is one geom '<name>_<piece>'. Collision
    geoms carry `obj.density`, so MuJoCo computes mass and inertia itself
    (about 0.099 kg for DGN meshes, exactly `obj.mass` for primitives); the
    harness applies the object's weight as an external force anyway.
    """
    pose = IDENTITY_POSE if pose is None else check_pose(pose)
    body = spec.worldbody.add_body(name=name, pos=pose[:3], quat=pose[3:])
    body.add_freejoint(name=f"{name}_joint")
    for piece in obj.pieces:
        geom_name = f"{name}_{piece.name}"
        common = dict(condim=MJ_CONDIM, friction=_mj_friction(obj), density=obj.density)
        if piece.shape == "convex":
            spec.add_mesh(name=geom_name, file=piece.mesh_path, scale=[piece.scale] * 3)
            body.add_geom(name=f"{geom_name}_visual", type=mujoco.mjtGeom.mjGEOM_MESH,
                          meshname=geom_name, density=0.0, contype=0, conaffinity=0,
                          group=MJ_VISUAL_GROUP, rgba=OBJECT_RGBA)
            body.add_geom(name=geom_name, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=geom_name,
                          group=MJ_COLLISION_GROUP, **common)
        else:
            body.add_geom(name=geom_name, type=_MJ_TYPES[piece.shape],
                          size=_mj_geom_size(piece), rgba=OBJECT_RGBA, **common)
    return body


def add_table_to_mjspec(spec: mujoco.MjSpec, name: str = TABLE_NAME,
                        obj: ObjectModel | None = None):
    """Adds the table: a plane geom `name` at z = 0 on the world body; returns the MjsGeom.

    condim 4 and friction [0.6, 0.02, 0.0001] (or `obj`'s), default solref / solimp.
    """
    friction = _mj_friction(obj) if obj is not None else [0.6, 0.02, 1e-4]
    return spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_PLANE,
                                   size=[0.0, 0.0, 0.05], condim=MJ_CONDIM, friction=friction,
                                   rgba=TABLE_RGBA)


# -- poses ------------------------------------------------------------------------------
_DIRECTIONS = np.array([(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)],
                       dtype=float)
PERTURBATION_DIRECTIONS = _DIRECTIONS / np.linalg.norm(_DIRECTIONS, axis=1, keepdims=True)
"""(8, 2) unit xy directions of the reference's position perturbations, world frame,
in its order: episode suffix `_pos_i` is row i."""
PERTURBATION_DIRECTIONS.setflags(write=False)


def check_pose(pose, field: str = "pose") -> np.ndarray:
    """A copy of `pose` as 7 floats [x y z qw qx qy qz] with a unit quaternion.

    Raises:
        InvalidInput: not 7 finite numbers, or a quaternion norm off 1 by more than 1e-3.
    """
    pose = np.array(pose, dtype=float).reshape(-1)
    if pose.shape != (7,) or not np.all(np.isfinite(pose)):
        raise InvalidInput(f"'{field}' must be 7 finite numbers x y z qw qx qy qz (m, wxyz)")
    norm = np.linalg.norm(pose[3:])
    if abs(norm - 1.0) > 1e-3:
        raise InvalidInput(f"'{field}' quaternion qw qx qy qz must be unit, norm is {norm:.4f}")
    pose[3:] /= norm
    return pose


def pose_to_rigid_transform(pose) -> RigidTransform:
    """X_WO from [x y z qw qx qy qz]."""
    pose = check_pose(pose)
    return RigidTransform(Quaternion(pose[3:]), pose[:3])


def rigid_transform_to_pose(X_WO: RigidTransform) -> np.ndarray:
    """[x y z qw qx qy qz] of X_WO, with qw >= 0."""
    q = X_WO.rotation().ToQuaternion().wxyz()
    return np.r_[X_WO.translation(), q if q[0] >= 0 else -q]


def object_pose_offset(pose, offset_xy) -> np.ndarray:
    """`pose` with its position moved by `offset_xy` (2,) in the world xy plane, m."""
    pose = check_pose(pose)
    offset = np.asarray(offset_xy, dtype=float).reshape(-1)
    if offset.shape != (2,) or not np.all(np.isfinite(offset)):
        raise InvalidInput("'offset_xy' must be 2 finite numbers (world x, y shift in m)")
    pose[:2] += offset
    return pose


def perturbed_pose(pose, distance: float, index: int) -> np.ndarray:
    """The reference's perturbation `index` (0..7): `pose` moved `distance` m along
    PERTURBATION_DIRECTIONS[index] (distance 0 gives the pose itself)."""
    if not (isinstance(distance, numbers.Real) and math.isfinite(distance) and distance >= 0):
        raise InvalidInput(f"perturbation 'distance' must be finite and >= 0 m, got {distance!r}")
    if isinstance(index, bool) or not isinstance(index, numbers.Integral) or not (
            0 <= index < len(PERTURBATION_DIRECTIONS)):
        raise InvalidInput(f"perturbation 'index' must be an integer in 0..7, got {index!r}")
    return object_pose_offset(pose, float(distance) * PERTURBATION_DIRECTIONS[int(index)])


def place_on_table(obj: ObjectModel, pose, clearance: float = 0.0) -> np.ndarray:
    """`pose` with z set so that the object's lowest point is `clearance` m above z = 0.

    The dgn_subset poses leave the lowest vertex 0.1-3.7 mm below the table;
    MuJoCo pushes the object out gently, a stiff Drake object hops (see the
    module docstring). Use this to start at rest on the table, or with a drop
    height.
    """
    pose = check_pose(pose)
    R_WO = RotationMatrix(Quaternion(pose[3:])).matrix()
    pose[2] = obj.bottom_offset(R_WO) + clearance
    return pose


def height_above_table(obj: ObjectModel, pose) -> float:
    """Height of the object's lowest point above z = 0 at `pose`, m (negative: penetration)."""
    return float(obj.aabb(check_pose(pose))[0][2])


def set_drake_object_pose(plant: MultibodyPlant, context, body: RigidBody, pose) -> None:
    """Sets the free body's pose X_WO (and zero velocity) in the plant's context."""
    plant.SetFreeBodyPose(context, body, pose_to_rigid_transform(pose))
    plant.SetFreeBodySpatialVelocity(context, body, SpatialVelocity.Zero())


def set_mujoco_object_pose(model: mujoco.MjModel, data: mujoco.MjData, pose,
                           name: str = "object") -> None:
    """Writes X_WO into the free joint '<name>_joint' of `data` and zeroes its velocity."""
    try:
        joint = model.joint(f"{name}_joint")
    except KeyError:
        raise InvalidInput(f"the MuJoCo model has no joint '{name}_joint'; add the object with "
                           "add_object_to_mjspec(spec, obj, name=...)") from None
    adr, vadr = int(joint.qposadr[0]), int(joint.dofadr[0])
    data.qpos[adr:adr + 7] = check_pose(pose)
    data.qvel[vadr:vadr + 6] = 0.0
