#pragma once
// Automatic placement (paper section 5): a virtual object falls under "gravity" one pixel at a
// time until it touches a real surface, then rotates about the contact point until a second
// contact, then about the contact edge until a third: it is at rest. Also interactive moves
// that stop at the first contact.
//
// Frames: every pose is T_camera_object (object frame -> camera optical frame, x right,
// y down, z forward, metres); contact points are in the camera frame, metres. The parent
// frame of the object is the camera, so the paper's G_pc equals G_cc here.
//
// Modes:
// - kPaper: exactly the paper's stepping. The translation step G_cc is computed so that the
//   tested vertex nearest the camera (it moves fastest in the image) moves exactly one pixel
//   along the gravity direction: project it, step one pixel, back-project at the same z, take
//   the difference. It is added to the translation step by step until a tested vertex
//   collides; every step queries every tested point. Rotation steps likewise use one theta.
// - kFast: the same steps, but the first colliding step is found by a hierarchical search
//   over (groups of tested points) x (ranges of steps): a group's swept volume over a range
//   is bounded, projected, and tested against the min-depth pyramid; only ranges that may
//   collide are split, down to single points at single steps, which are the paper's point
//   queries. No surface is skipped, however thin, and the first contact is the very step
//   kPaper finds, so both modes end in the same pose.
// - Steps are held constant over blocks of up to block_steps steps (rotation: block_angle_rad)
//   and recomputed from the pose at each block start, so that "no tested vertex moves more
//   than one pixel per step" keeps holding while the object turns or changes depth; with
//   screen gravity the recomputed translation step is the same one.
//
// Details the paper leaves open, as implemented:
// - Step back: the step at which a tested point collides is not taken; the object stays at
//   the last free pose, so the result never penetrates (it rests at most one step above).
// - Contact points are the tested points that collided (object-fixed); rotation is about
//   their positions at the last free pose.
// - Rotation: axis N = sum_i (P_i - P_c) x G (G the unit gravity direction in the camera
//   frame), rotated by +theta (right hand), which moves the points along gravity on
//   balance. Second contact: about the contact edge, sign chosen by N . edge. P_max is the
//   tested point farthest from the rotation axis; theta is the paper's
//   arccos((r . (r + G_cc)) / (|r| |r + G_cc|)) with r = P_max - P_c and G_cc the one-pixel
//   gravity step at P_max, then reduced when needed so that no tested point moves more than
//   one pixel in a step.
// - Vanishing torque (|N| or |N . edge| below 1e-9 of sum |r_i|): the object balances, status
//   kRested with one or two contacts.
// - Several points colliding at once count as several contacts; contacts within 1e-6 of the
//   object size of each other or collinear within that count once. A rotation blocked by a
//   contact that adds no new support (collinear with the edge) also ends at rest.
// - A rotation that turns past max_tip_angle_rad without a further contact ends with
//   kNoSupport (the object would tip over; the paper does not model falling off).
// - Gravity not in screen space (camera, object, world): steps go along that 3D direction,
//   scaled so the fastest-moving tested point moves exactly one pixel. Object-space gravity
//   is taken in the object frame of the start pose and held fixed in the camera frame.
// - Third contact: at rest, as in the paper; with check_support the support polygon must also
//   hold the centroid of the tested points, else the object tips about the overhung edge.
//
// Thread-safety: the functions keep no state; the collider they are given is used (and its
// counters incremented) by one call at a time.

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <argraph/core/expected.h>
#include <argraph/placement/depth_collider.h>
#include <argraph/placement/mesh.h>
#include <argraph/scene/pose.h>

namespace argraph::placement {

enum class PlacementMode { kPaper, kFast };

/// The frame a gravity vector is given in.
enum class GravityFrame {
  kScreen,  // pixels: (x right, y down) of the image; z ignored. Default (0, 1): down.
  kCamera,  // the camera optical frame
  kObject,  // the object frame at the start pose
  kWorld,   // a world frame; needs T_camera_world
};

struct Gravity {
  /// Frame of `direction`; the paper's default is the screen.
  GravityFrame frame = GravityFrame::kScreen;
  /// Direction (any length > 0); screen: (du, dv, ignored) in pixels.
  Eigen::Vector3d direction{0, 1, 0};
  /// For kWorld: world -> camera transform (only its rotation is used).
  scene::Pose T_camera_world = scene::Pose::Identity();
};

struct PlacementOptions {
  /// kPaper reproduces the paper step by step; kFast reaches the same rest pose with far
  /// fewer collision queries.
  PlacementMode mode = PlacementMode::kPaper;
  /// Which way objects fall.
  Gravity gravity;
  /// Upper bound on translation plus rotation steps: bounds the run time when nothing
  /// supports the object (it then ends with kNoSupport or kStepBudgetExhausted).
  int max_steps = 10000;
  /// A rotation about a contact that turns this far without a further contact means the
  /// object tips over: stop with kNoSupport rather than spin.
  double max_tip_angle_rad = 1.5707963267948966;
  /// Steps per block: the step is computed at a block start and held for the block (both
  /// modes, so they agree). Longer blocks let kFast skip more free space per query; shorter
  /// ones follow changes of pixel speed more closely.
  int block_steps = 256;
  /// The most a block of rotation steps turns (radians): keeps the one-pixel bound valid and
  /// kFast's swept bounds tight.
  double block_angle_rad = 0.2;
  /// Off (the paper): the third contact ends the placement. On: at three or more contacts the
  /// centroid of the tested points must project (along gravity) inside the support polygon
  /// of the contacts; otherwise the object tips about the polygon edge it overhangs, and goes
  /// on until it is supported (or tips past max_tip_angle_rad: kNoSupport).
  bool check_support = false;
  bool IsValid(std::string* error) const;
};

/// How a placement or move ended.
enum class PlacementStatus {
  kRested,              // third contact reached (or balanced: torque vanished)
  kNoSupport,           // step budget spent while falling, or tipped past max_tip_angle_rad
  kLeftImage,           // every tested point is off-image: nothing can support it any more
  kStartedInCollision,  // a tested point collides at the start pose; nothing was moved
  kStepBudgetExhausted, // step budget spent while rotating on its contacts
  kStoppedAtContact,    // a move stopped at its first contact
  kMoveCompleted,       // a move reached its end without contact
};
/// "rested", "no_support", "left_image", "started_in_collision", "step_budget_exhausted",
/// "stopped_at_contact", "move_completed".
const char* to_string(PlacementStatus status);

/// The result of one placement or move.
struct PlacementSummary {
  PlacementStatus status = PlacementStatus::kRested;
  /// Why it ended, for people.
  std::string message;
  /// Final pose (never penetrating unless kStartedInCollision: then the start pose).
  scene::Pose T_camera_object = scene::Pose::Identity();
  /// Contact points at the final pose, camera frame, metres (within one step of a surface).
  std::vector<Eigen::Vector3d> contacts_camera_m;
  int translation_steps = 0;  // accepted one-pixel translation steps
  int rotation_steps = 0;     // accepted rotation steps
  std::uint64_t point_queries = 0;
  std::uint64_t region_queries = 0;  // kFast only: swept-volume tests on the pyramid
  std::uint64_t region_tile_reads = 0;  // kFast only: pyramid tiles those tests read (<= 4 each)
  double ms = 0;  // wall time of the call (steady clock), milliseconds
  int steps() const { return translation_steps + rotation_steps; }
  /// Collision queries: point queries plus region queries (each one lookup of <= 4 tiles).
  std::uint64_t queries() const { return point_queries + region_queries; }
};

/// What one accepted step did (for checks and visualisation).
enum class StepKind { kTranslate, kRotateAboutPoint, kRotateAboutEdge, kMove };
struct StepEvent {
  int index = 0;  // 0-based over all accepted steps
  StepKind kind = StepKind::kTranslate;
  scene::Pose T_before;
  scene::Pose T_after;
};
/// Called for every accepted step, in order, on the calling thread; must not throw.
using StepObserver = std::function<void(const StepEvent&)>;

/// Drops the object (tested points in the object frame, metres; see tested_points()) from
/// T_camera_object until it rests on the depth map. Fails with kInvalidArgument for bad
/// options or no points; every other outcome is a status of the summary.
Result<PlacementSummary, PlacementError> drop_on_depth(const DepthCollider& collider,
                                                      const std::vector<Eigen::Vector3d>& points_object_m,
                                                      const scene::Pose& T_camera_object,
                                                      const PlacementOptions& options = {},
                                                      const StepObserver& observer = {});

/// Interactive move: from T_camera_start, translate by translation_camera_m (camera frame)
/// while rotating by rotation_camera (camera-frame rotation about the object origin),
/// interpolated in steps that move no tested point more than one pixel; stops at the last
/// free step before the first contact (kStoppedAtContact) or at the end (kMoveCompleted).
/// Uses point queries at every step in both modes.
Result<PlacementSummary, PlacementError> move_on_depth(const DepthCollider& collider,
                                                      const std::vector<Eigen::Vector3d>& points_object_m,
                                                      const scene::Pose& T_camera_start,
                                                      const Eigen::Vector3d& translation_camera_m,
                                                      const Eigen::Quaterniond& rotation_camera,
                                                      const PlacementOptions& options = {},
                                                      const StepObserver& observer = {});

}  // namespace argraph::placement
