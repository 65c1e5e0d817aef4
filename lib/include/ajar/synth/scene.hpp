// Synthetic door scenes: the scene model (walls, floor, door leaves, cabinets, drawers, handles,
// lights), its random sampling, and the exact 3D truth of every front and handle.
//
// World frame of a scene: z up, floor at z = 0; the wall's front surface is the plane y = 0 and
// the robot stands in the room at y < 0 looking toward +y; x runs to the right along the wall
// as seen from the robot. Robot base frame (REP-103): on the floor, x forward, y left, z up.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "ajar/core/rig.hpp"
#include "ajar/synth/raycast.hpp"

namespace ajar::synth {

/// What a scene shows.
enum class SceneKind {
  kDoor,     ///< wall with a door opening, casing and a hinged door leaf
  kCabinet,  ///< cabinet (floor-standing or wall-mounted) with one or two hinged doors
  kDrawer,   ///< chest of drawers, some pulled out
  kMixed,    ///< one of the above, chosen per frame (per sequence with --sequence)
};
/// Parses "door" | "cabinet" | "drawer" | "mixed"; throws std::invalid_argument otherwise.
SceneKind ParseSceneKind(const std::string& name);
/// "door" | "cabinet" | "drawer" | "mixed".
std::string SceneKindName(SceneKind kind);

/// Handle types (DESIGN §5 "type").
enum class HandleType { kLever, kKnob, kBar };
/// "lever" | "knob" | "bar".
std::string HandleTypeName(HandleType type);

/// Role of a scene part; every primitive belongs to one part.
enum class PartKind {
  kWall, kFloor, kCeiling, kCasing, kFurniture,  ///< static background
  kDoorLeaf,      ///< door leaf (truth class "door"), its glass pane included
  kCabinetDoor,   ///< hinged cabinet door (truth class "cabinet_door")
  kDrawerFront,   ///< drawer front with its drawer box (truth class "cabinet_door", part "drawer")
  kHandle,        ///< lever, knob or bar pull with its rosette / standoffs (truth class "handle")
  kHand,          ///< hand-like occluder
};

/// One part of a scene (an object of the id buffer).
struct Part {
  PartKind kind = PartKind::kWall;  ///< role of the part
  int front = -1;  ///< for handles: index into Scene::fronts of the front it is mounted on
};

/// Truth of one door leaf, cabinet door or drawer front (world frame).
struct FrontTruth {
  int part = -1;                       ///< index into Scene::parts
  PartKind kind = PartKind::kDoorLeaf; ///< door leaf, cabinet door or drawer front
  bool hinged = true;                  ///< false for drawers
  /// A point on the hinge axis at floor height (z = 0); meaningful when hinged.
  Eigen::Vector3d hinge_point_world = Eigen::Vector3d::Zero();
  Eigen::Vector3d hinge_direction_world = Eigen::Vector3d::UnitZ();  ///< unit, up
  std::string hinge_side;              ///< "left" | "right" seen from the robot's room, "" for drawers
  bool opens_toward_camera = true;     ///< pull (true) or push (false) door
  double angle_rad = 0.0;              ///< opening angle about the hinge, 0 = closed
  double opening_m = 0.0;              ///< drawer pull-out distance
  double width_m = 0.0, height_m = 0.0, thickness_m = 0.0;  ///< size of the leaf / front, metres
  bool glass = false;                  ///< has a glass pane
  /// Corners of the handle-side face: hinge-bottom, latch-bottom, latch-top, hinge-top
  /// (drawers: left-bottom, right-bottom, right-top, left-top as seen from the robot's room).
  std::array<Eigen::Vector3d, 4> face_corners_world;
  /// Unit normal of the handle-side face, pointing out of the front (into the robot's room when closed).
  Eigen::Vector3d outward_normal_world = -Eigen::Vector3d::UnitY();
  std::vector<int> primitives;         ///< primitives of the front (leaf boxes, glass, drawer box)
};

/// Truth of one handle (world frame). Definitions in datasets/README.md.
struct HandleTruth {
  int part = -1;   ///< index into Scene::parts
  int front = -1;  ///< index into Scene::fronts
  HandleType type = HandleType::kLever;  ///< lever, knob or bar pull
  /// Lever: point on the lever's rotation axis on the arm's centre line; knob: knob centre;
  /// bar: bar midpoint on its centre line.
  Eigen::Vector3d p1_world = Eigen::Vector3d::Zero();
  std::optional<Eigen::Vector3d> p2_world;  ///< lever: push point on the arm's centre line, 20 mm from the tip
  /// Lever: rotation axis = door normal out of the handle face; knob: knob axis out of the
  /// door; bar: pull direction (out of the front).
  Eigen::Vector3d v1_world = -Eigen::Vector3d::UnitY();
  Eigen::Vector3d mp_world = Eigen::Vector3d::Zero();   ///< handle midpoint M_p (ARMAR)
  std::optional<Eigen::Vector3d> axis_world;            ///< unit, along the long side; null for knobs
  std::optional<std::array<Eigen::Vector3d, 2>> ends_world;  ///< centre-line end points; null for knobs
  std::optional<Eigen::Vector3d> ip_world;  ///< ARMAR interest point I_p: lever latch-side end, knob centre
  std::optional<std::string> turn;          ///< lever: "clockwise" | "anticlockwise" seen from the robot
  double proud_m = 0.0;                     ///< distance of p1 from the face it is mounted on
  double length_m = 0.0;                    ///< lever arm / bar length; knob diameter
  std::vector<int> primitives;              ///< primitives of the handle
};

/// A point light (world frame), linear RGB intensity.
struct Light {
  Eigen::Vector3d position_world = Eigen::Vector3d(0, -1, 2.5);  ///< metres, world frame
  Eigen::Vector3f rgb = Eigen::Vector3f::Ones();                   ///< linear RGB intensity
};

/// A complete scene for one frame.
struct Scene {
  SceneKind kind = SceneKind::kDoor;  ///< door, cabinet or drawer (never kMixed)
  std::vector<Primitive> primitives;  ///< all geometry
  std::vector<Part> parts;            ///< objects of the id buffer
  std::vector<FrontTruth> fronts;     ///< the target front first
  std::vector<HandleTruth> handles;   ///< the target handle first
  std::vector<Light> lights;          ///< point lights
  Eigen::Vector3f ambient_rgb = Eigen::Vector3f::Constant(0.3f);  ///< ambient light, linear RGB
  Eigen::Vector3f background_rgb = Eigen::Vector3f::Constant(0.2f);  ///< rays that hit nothing
  Eigen::Isometry3d world_from_base = Eigen::Isometry3d::Identity();  ///< robot base on the floor
  bool cameras_covered = false;       ///< both cameras covered: images uniform, no depth
  float cover_level = 0.0f;           ///< grey level of covered images, [0,1]
  std::vector<std::string> events;    ///< "hand", "covered" (sequence events of this frame)
};

/// Options of the scene sampler. Angles in radians, lengths in metres.
struct SceneOptions {
  SceneKind kind = SceneKind::kDoor;  ///< what the scenes show
  double min_distance_m = 0.5;        ///< horizontal camera-to-target-handle distance, lower bound
  double max_distance_m = 2.5;        ///< upper bound
  double max_yaw_rad = 0.349;         ///< viewing direction within ±this of the front's normal (20°)
  /// Single frames: opening angle uniform in [0, this]; 60° (the `ajar synth --max-open-deg` default).
  double max_open_angle_rad = 1.0471975511965976;  // 60.0 * M_PI / 180.0 to the bit (public headers stay C++17)
  double max_drawer_open_m = 0.3;     ///< single frames: drawer pull-out uniform in [0, this]
  double glass_probability = 0.15;    ///< probability that a door leaf has a glass pane
  double hand_probability = 0.0;      ///< single frames: probability of a hand-like occluder on the handle
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// Options of `--sequence`: the target front opens over the frames.
struct SequenceOptions {
  bool enabled = false;               ///< render a sequence instead of independent frames
  /// Door/cabinet angle at the last frame (0 at the first); 83° (the `ajar synth --final-angle-deg` default).
  double final_angle_rad = 1.4486232791552935;  // 83.0 * M_PI / 180.0 to the bit
  double final_drawer_open_m = 0.35;  ///< drawer pull-out at the last frame
  bool events = true;                 ///< hand occlusion and covered cameras (sequences of >= 10 frames)
  double hand_begin = 0.12, hand_end = 0.30;        ///< hand occluder over this fraction of the frames
  double covered_begin = 0.40, covered_end = 0.55;  ///< both cameras covered over this fraction
  double camera_motion_probability = 0.5;  ///< probability that the camera drifts slowly (else still)
  /// The camera stands on the latch side, its bearing from the handle this far off the wall
  /// normal (so that the opening leaf turns the handle away from it and hides it at large angles).
  double min_bearing_rad = 0.45, max_bearing_rad = 0.7;
  /// Floors of the horizontal camera-to-handle distance of a sequence: it is drawn from
  /// [max(SceneOptions::min_distance_m, min_camera_distance_m), max(max_distance_m,
  /// max_camera_distance_m)], metres. The defaults keep the camera outside the opening leaf's sweep
  /// with room to spare; closer cameras (e.g. 0.9 m, for the tracker's ≤ 1.2 m figures) need more of
  /// the 300 placement attempts. When none of those frames the handle at the first and last frame
  /// (a handle far below a high camera), up to 300 more stand farther back, to 1.5 m beyond the
  /// range; failing those too, the placement that came closest is used.
  double min_camera_distance_m = 1.2, max_camera_distance_m = 1.3;
  /// A sequence also gets `hand.csv` (WriteSynthDataset): a simulated hand trajectory for
  /// `ajar track --hand`, the hand holding the handle from the first frame: per frame, time
  /// frame / frame_rate_hz and the true M_p (left camera frame) + Gaussian noise of σ
  /// hand_sigma_m per axis (seeded from the dataset seed; the images do not depend on it).
  double frame_rate_hz = 15.0;
  double hand_sigma_m = 0.008;
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// The rig of a synthetic dataset and where it sits on the robot.
struct SynthRig {
  Rig rig;                                        ///< written to rig.yaml
  Eigen::Isometry3d base_from_camera = Eigen::Isometry3d::Identity();  ///< left camera on the base
  Eigen::Isometry3d base_from_laser = Eigen::Isometry3d::Identity();   ///< laser on the base
  /// Left camera pose in the world for a base pose.
  Eigen::Isometry3d CameraFromWorld(const Eigen::Isometry3d& world_from_base) const {
    return (world_from_base * base_from_camera).inverse();
  }
};

/// Samples the scene of frame `frame` (of `frame_count` frames): layout from `seed` (one layout
/// for the whole sequence when `sequence.enabled`, else one per frame), robot pose, lights,
/// occluders and events. Deterministic. Throws std::invalid_argument on invalid options.
Scene MakeScene(const SceneOptions& options, const SequenceOptions& sequence, const SynthRig& rig,
                std::uint64_t seed, int frame, int frame_count);

}  // namespace ajar::synth
