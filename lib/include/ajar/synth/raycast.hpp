// Analytic ray casting of oriented boxes, capped cylinders and ellipsoids: the geometry kernel
// of the synthetic-scene renderer (camera images, depth, id buffer, laser scans all use it, so
// every sensor sees exactly the same surfaces).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <limits>
#include <vector>

namespace ajar::synth {

/// Shape of a primitive, in its local frame.
enum class Shape : std::uint8_t {
  kBox,        ///< axis-aligned box centred at the origin, half sizes half_extents_m
  kCylinder,   ///< capped cylinder along local z, radius half_extents_m.x(), half length half_extents_m.z()
  kEllipsoid,  ///< ellipsoid centred at the origin, semi-axes half_extents_m (a sphere when all equal)
};

/// Procedural surface textures (evaluated from the texture coordinates of a hit, metres).
enum class Texture : std::uint8_t {
  kPlain,   ///< uniform albedo
  kPaint,   ///< painted surface: albedo with faint low-frequency mottling and fine grain
  kWood,    ///< wood grain along local z (vertical on door leaves), rings mixing albedo and albedo2
  kPlanks,  ///< floor planks along local x, alternating albedo / albedo2 with wood grain
  kTiles,   ///< square tiles (texture_scale_m) with grout in albedo2
  kSkin,    ///< skin (hand-like occluder): albedo with soft mottling
};

/// Reflectance of a primitive (Phong model, linear RGB in [0,1]).
struct Material {
  Eigen::Vector3f albedo = Eigen::Vector3f(0.7f, 0.7f, 0.7f);   ///< diffuse colour, linear RGB
  Eigen::Vector3f albedo2 = Eigen::Vector3f(0.5f, 0.5f, 0.5f);  ///< second texture colour
  Texture texture = Texture::kPlain;  ///< procedural pattern
  float texture_scale_m = 0.3f;   ///< characteristic texture size, metres (tiles, planks)
  std::uint32_t texture_seed = 0; ///< varies the noise pattern between surfaces
  float specular = 0.05f;         ///< specular weight
  float shininess = 8.0f;         ///< Phong exponent
  bool metallic = false;          ///< specular tinted by the albedo, plus a reflected environment
  bool glass = false;             ///< transparent tinted pane; depth sensors see no return on it
};

/// One scene primitive. `part` indexes the scene's part list (wall, door leaf, handle ...), so
/// the id buffer can tell which object a pixel shows.
struct Primitive {
  Shape shape = Shape::kBox;                                           ///< box, cylinder or ellipsoid
  Eigen::Isometry3d world_from_local = Eigen::Isometry3d::Identity();  ///< pose of the local frame
  Eigen::Vector3d half_extents_m = Eigen::Vector3d::Constant(0.5);     ///< half sizes, see Shape
  /// Added to the local hit point to get texture coordinates, so the sub-boxes of one leaf
  /// share one continuous texture (metres, in the local axes).
  Eigen::Vector3d texture_offset_m = Eigen::Vector3d::Zero();
  Material material;  ///< reflectance
  int part = 0;       ///< index into Scene::parts
};

/// "No hit" ray parameter.
inline constexpr double kNoHit = std::numeric_limits<double>::infinity();

/// Smallest ray parameter t > t_min where origin + t·direction enters the primitive, in the
/// primitive's local frame (unscaled; `direction` need not be unit, t scales with it).
/// Returns kNoHit when the ray misses or starts inside.
double IntersectLocal(Shape shape, const Eigen::Vector3d& half_extents_m, const Eigen::Vector3d& origin_local,
                      const Eigen::Vector3d& direction_local, double t_min = 0.0);

/// Outward unit surface normal at a local surface point (local frame).
Eigen::Vector3d NormalLocal(Shape shape, const Eigen::Vector3d& half_extents_m, const Eigen::Vector3d& p_local);

/// A ray hit: ray parameter, primitive index (-1 = none).
struct RayHit {
  double t = kNoHit;   ///< ray parameter of the hit (metres for a unit direction)
  int primitive = -1;  ///< index of the primitive hit
};

/// Casts one ray (world frame) against all primitives (no culling; for laser scans and tests).
/// Primitives with material.glass are skipped when `skip_glass`.
RayHit CastRay(const std::vector<Primitive>& primitives, const Eigen::Vector3d& origin_world,
               const Eigen::Vector3d& direction_world, double t_min = 0.0, bool skip_glass = false);

}  // namespace ajar::synth
