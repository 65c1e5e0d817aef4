#include "ajar/synth/scene.hpp"

#include <algorithm>
#include <limits>
#include <cmath>
#include <stdexcept>

#include "ajar/synth/random.hpp"

namespace ajar::synth {

namespace {

using Eigen::Isometry3d;
using Eigen::Vector3d;
using Eigen::Vector3f;

// RNG stream tags (MixSeed's second argument): changing one never changes another stream.
constexpr std::uint64_t kLayoutStream = 0x4c41594f5554ULL;    // "LAYOUT"
constexpr std::uint64_t kSequenceStream = 0x53455155454eULL;  // "SEQUEN"

[[noreturn]] void Bad(const std::string& field, const std::string& why) {
  throw std::invalid_argument("synth option " + field + ": " + why);
}

Isometry3d Pose(const Eigen::Matrix3d& R, const Vector3d& t) {
  Isometry3d T = Isometry3d::Identity();
  T.linear() = R;
  T.translation() = t;
  return T;
}
Eigen::Matrix3d RotZ(double a) { return Eigen::AngleAxisd(a, Vector3d::UnitZ()).toRotationMatrix(); }
// Local z along world x / world y (for cylinders lying horizontally).
Eigen::Matrix3d ZAlongX() {
  Eigen::Matrix3d R;
  R << 0, 0, 1, 0, 1, 0, -1, 0, 0;  // columns: local x -> -world z, local y -> y, local z -> world x
  return R;
}
Eigen::Matrix3d ZAlongY() {
  Eigen::Matrix3d R;
  R << 1, 0, 0, 0, 0, 1, 0, -1, 0;  // local z -> world y
  return R;
}

Vector3f Rgb(double r, double g, double b) { return Vector3f(float(r), float(g), float(b)); }
// sRGB 0..1 to linear.
Vector3f SrgbToLinear(const Vector3f& c) {
  Vector3f out;
  for (int i = 0; i < 3; ++i) out[i] = std::pow(c[i], 2.2f);
  return out;
}
Vector3f Jitter(SynthRng& rng, const Vector3f& srgb, double amount) {
  Vector3f c = srgb;
  const double k = rng.Uniform(1.0 - amount, 1.0 + amount);
  for (int i = 0; i < 3; ++i) c[i] = float(std::clamp(c[i] * k * rng.Uniform(1.0 - amount / 2, 1.0 + amount / 2), 0.0, 1.0));
  return SrgbToLinear(c);
}

Material Paint(SynthRng& rng, const Vector3f& srgb) {
  Material m;
  m.albedo = Jitter(rng, srgb, 0.08);
  m.albedo2 = m.albedo * 0.9f;
  m.texture = Texture::kPaint;
  m.texture_seed = static_cast<std::uint32_t>(rng.Next());
  m.specular = float(rng.Uniform(0.03, 0.12));
  m.shininess = float(rng.Uniform(8, 30));
  return m;
}

Material Wood(SynthRng& rng) {
  static const Vector3f kTones[] = {Rgb(0.62, 0.42, 0.25), Rgb(0.50, 0.32, 0.18), Rgb(0.75, 0.58, 0.38),
                                    Rgb(0.40, 0.24, 0.14), Rgb(0.68, 0.50, 0.33)};
  Material m;
  const Vector3f base = kTones[rng.UniformInt(0, 4)];
  m.albedo = Jitter(rng, base, 0.1);
  m.albedo2 = m.albedo * float(rng.Uniform(0.55, 0.75));
  m.texture = Texture::kWood;
  m.texture_seed = static_cast<std::uint32_t>(rng.Next());
  m.texture_scale_m = float(rng.Uniform(0.03, 0.07));  // mean ring spacing
  m.specular = float(rng.Uniform(0.05, 0.2));
  m.shininess = float(rng.Uniform(10, 40));
  return m;
}

Material DoorMaterial(SynthRng& rng) {
  if (rng.Bernoulli(0.5)) return Wood(rng);
  static const Vector3f kPaints[] = {Rgb(0.93, 0.93, 0.90), Rgb(0.80, 0.80, 0.78), Rgb(0.55, 0.62, 0.70),
                                     Rgb(0.45, 0.30, 0.25), Rgb(0.70, 0.75, 0.62), Rgb(0.25, 0.28, 0.32),
                                     Rgb(0.85, 0.78, 0.62)};
  return Paint(rng, kPaints[rng.UniformInt(0, 6)]);
}

Material WallMaterial(SynthRng& rng) {
  static const Vector3f kWalls[] = {Rgb(0.92, 0.91, 0.87), Rgb(0.85, 0.82, 0.74), Rgb(0.78, 0.82, 0.85),
                                    Rgb(0.80, 0.86, 0.78), Rgb(0.93, 0.88, 0.75), Rgb(0.70, 0.70, 0.70),
                                    Rgb(0.88, 0.80, 0.80)};
  Material m = Paint(rng, kWalls[rng.UniformInt(0, 6)]);
  m.specular = 0.02f;
  return m;
}

Material FloorMaterial(SynthRng& rng) {
  Material m;
  if (rng.Bernoulli(0.5)) {
    m = Wood(rng);
    m.texture = Texture::kPlanks;
    m.texture_scale_m = float(rng.Uniform(0.12, 0.22));  // plank width
  } else {
    static const Vector3f kTiles[] = {Rgb(0.75, 0.73, 0.70), Rgb(0.55, 0.55, 0.57), Rgb(0.80, 0.74, 0.62),
                                      Rgb(0.35, 0.35, 0.38)};
    m.albedo = Jitter(rng, kTiles[rng.UniformInt(0, 3)], 0.08);
    m.albedo2 = m.albedo * 0.6f;
    m.texture = Texture::kTiles;
    m.texture_scale_m = float(rng.Uniform(0.3, 0.6));
    m.texture_seed = static_cast<std::uint32_t>(rng.Next());
    m.specular = float(rng.Uniform(0.1, 0.3));
    m.shininess = 40.0f;
  }
  return m;
}

Material MetalMaterial(SynthRng& rng) {
  static const Vector3f kMetals[] = {Rgb(0.78, 0.78, 0.80), Rgb(0.85, 0.70, 0.40), Rgb(0.60, 0.60, 0.62),
                                     Rgb(0.90, 0.90, 0.92), Rgb(0.20, 0.20, 0.21), Rgb(0.55, 0.45, 0.35)};
  Material m;
  const int k = rng.UniformInt(0, 5);
  m.albedo = Jitter(rng, kMetals[k], 0.05);
  m.albedo2 = m.albedo;
  m.metallic = true;
  m.specular = float(k == 4 ? rng.Uniform(0.3, 0.5) : rng.Uniform(0.7, 1.0));
  m.shininess = float(rng.Uniform(25, 90));
  return m;
}

Material GlassMaterial() {
  Material m;
  m.albedo = Rgb(0.60, 0.72, 0.72);
  m.glass = true;
  m.specular = 0.8f;
  m.shininess = 80.0f;
  return m;
}

Material SkinMaterial(SynthRng& rng) {
  static const Vector3f kSkins[] = {Rgb(0.87, 0.68, 0.56), Rgb(0.72, 0.52, 0.40), Rgb(0.45, 0.31, 0.23),
                                    Rgb(0.93, 0.80, 0.70)};
  Material m;
  m.albedo = Jitter(rng, kSkins[rng.UniformInt(0, 3)], 0.05);
  m.albedo2 = m.albedo * 0.85f;
  m.texture = Texture::kSkin;
  m.texture_seed = static_cast<std::uint32_t>(rng.Next());
  m.specular = 0.08f;
  m.shininess = 10.0f;
  return m;
}

// Adds primitives and parts to a scene, remembering which primitives make up which part.
struct Builder {
  Scene& scene;

  int AddPart(PartKind kind, int front = -1) {
    scene.parts.push_back(Part{kind, front});
    return static_cast<int>(scene.parts.size()) - 1;
  }
  int Add(Shape shape, int part, const Isometry3d& world_from_local, const Vector3d& half, const Material& m,
          const Vector3d& tex_offset = Vector3d::Zero()) {
    Primitive p;
    p.shape = shape;
    p.world_from_local = world_from_local;
    p.half_extents_m = half;
    p.texture_offset_m = tex_offset;
    p.material = m;
    p.part = part;
    scene.primitives.push_back(p);
    return static_cast<int>(scene.primitives.size()) - 1;
  }
  // World-axis-aligned box from min/max corners.
  int AabbBox(int part, const Vector3d& lo, const Vector3d& hi, const Material& m) {
    return Add(Shape::kBox, part, Pose(Eigen::Matrix3d::Identity(), 0.5 * (lo + hi)), 0.5 * (hi - lo), m, 0.5 * (lo + hi));
  }
};

// Handle builders work in a front's frame F (x to the robot's right when closed, y into the
// wall, z up): the handle-side face is the plane y = face_y, the outward normal is -y. `toward_hinge` is the unit x direction (+1/-1) toward the hinge (lever
// points that way); 0 for drawers.
struct HandleSpec {
  HandleType type = HandleType::kLever;
  bool vertical_bar = true;
  Vector3d anchor_in_f = Vector3d::Zero();  // lever/knob axis or bar centre on the face (y = face_y)
};

HandleTruth BuildHandle(Builder& b, SynthRng& rng, const Isometry3d& world_from_f, const HandleSpec& spec,
                        int toward_hinge, int front_index) {
  HandleTruth h;
  h.type = spec.type;
  h.front = front_index;
  h.part = b.AddPart(PartKind::kHandle, front_index);
  const Material metal = MetalMaterial(rng);
  const Vector3d a = spec.anchor_in_f;  // on the face
  auto W = [&](const Vector3d& p) -> Vector3d { return world_from_f * p; };
  auto WR = [&](const Eigen::Matrix3d& R) -> Eigen::Matrix3d { return world_from_f.linear() * R; };
  const Vector3d out_f(0, -1, 0);
  auto add = [&](Shape s, const Eigen::Matrix3d& R, const Vector3d& c, const Vector3d& half) {
    h.primitives.push_back(b.Add(s, h.part, Pose(WR(R), W(c)), half, metal));
  };
  const double sx = toward_hinge == 0 ? 1.0 : static_cast<double>(toward_hinge);
  switch (spec.type) {
    case HandleType::kLever: {
      const double rr = rng.Uniform(0.022, 0.030), tr = rng.Uniform(0.006, 0.012);
      const double proud = rng.Uniform(0.05, 0.07);
      const double rn = rng.Uniform(0.008, 0.011);
      const double ra = rng.Uniform(0.008, 0.012);
      const double len = rng.Uniform(0.093, 0.14);
      if (rng.Bernoulli(0.7)) {
        add(Shape::kCylinder, ZAlongY(), a + Vector3d(0, -tr / 2, 0), Vector3d(rr, rr, tr / 2));
      } else {
        add(Shape::kBox, Eigen::Matrix3d::Identity(), a + Vector3d(0, -tr / 2, 0), Vector3d(rr * 0.8, tr / 2, rr * 1.6));
      }
      add(Shape::kCylinder, ZAlongY(), a + Vector3d(0, -(tr + proud) / 2, 0), Vector3d(rn, rn, (proud - tr) / 2));
      const Vector3d p1 = a + proud * out_f;
      const Vector3d start = p1 - sx * ra * Vector3d::UnitX();  // latch-side end (away from the hinge)
      const Vector3d tip = p1 + sx * len * Vector3d::UnitX();
      if (rng.Bernoulli(0.65)) {
        add(Shape::kCylinder, ZAlongX(), 0.5 * (start + tip), Vector3d(ra, ra, 0.5 * (len + ra)));
      } else {  // flat bar lever
        add(Shape::kBox, Eigen::Matrix3d::Identity(), 0.5 * (start + tip),
            Vector3d(0.5 * (len + ra), ra * 0.7, ra * 1.2));
      }
      h.p1_world = W(p1);
      h.p2_world = W(p1 + sx * (len - 0.02) * Vector3d::UnitX());
      h.ends_world = std::array<Vector3d, 2>{W(start), W(tip)};
      h.mp_world = W(0.5 * (start + tip));
      h.axis_world = world_from_f.linear() * (sx * Vector3d::UnitX());
      h.ip_world = W(start);
      // The lever points toward the hinge; pushed down, it turns anticlockwise when it points to
      // the robot's left (hinge on the left), clockwise when it points right.
      h.turn = sx < 0 ? "anticlockwise" : "clockwise";
      h.proud_m = proud;
      h.length_m = len;
      break;
    }
    case HandleType::kKnob: {
      const double rr = rng.Uniform(0.025, 0.03), tr = rng.Uniform(0.006, 0.01);
      const double proud = rng.Uniform(0.05, 0.065);
      const double rn = rng.Uniform(0.009, 0.013);
      const double rk = rng.Uniform(0.024, 0.032), dk = rk * rng.Uniform(0.7, 0.9);
      add(Shape::kCylinder, ZAlongY(), a + Vector3d(0, -tr / 2, 0), Vector3d(rr, rr, tr / 2));
      add(Shape::kCylinder, ZAlongY(), a + Vector3d(0, -(tr + proud) / 2, 0), Vector3d(rn, rn, (proud - tr) / 2));
      const Vector3d c = a + proud * out_f;
      add(Shape::kEllipsoid, Eigen::Matrix3d::Identity(), c, Vector3d(rk, dk, rk));
      h.p1_world = W(c);
      h.mp_world = h.p1_world;
      h.ip_world = h.p1_world;
      h.proud_m = proud;
      h.length_m = 2 * rk;
      break;
    }
    case HandleType::kBar: {
      const double len = spec.vertical_bar ? rng.Uniform(0.18, 0.42) : rng.Uniform(0.10, 0.30);
      const double rb = rng.Uniform(0.006, 0.012);
      const double proud = rng.Uniform(0.03, 0.055);
      const double rs = rb * rng.Uniform(0.6, 0.9);
      const Vector3d along = spec.vertical_bar ? Vector3d::UnitZ() : Vector3d::UnitX();
      const Vector3d c = a + proud * out_f;
      const double inset = std::min(0.025, 0.2 * len);
      for (double s : {-1.0, 1.0}) {
        const Vector3d foot = a + s * (0.5 * len - inset) * along;
        add(Shape::kCylinder, ZAlongY(), foot + Vector3d(0, -proud / 2, 0), Vector3d(rs, rs, proud / 2));
      }
      if (rng.Bernoulli(0.75)) {
        add(Shape::kCylinder, spec.vertical_bar ? Eigen::Matrix3d::Identity() : ZAlongX(), c,
            Vector3d(rb, rb, 0.5 * len));
      } else {
        const Vector3d half = spec.vertical_bar ? Vector3d(rb, rb * 0.8, 0.5 * len) : Vector3d(0.5 * len, rb * 0.8, rb);
        add(Shape::kBox, Eigen::Matrix3d::Identity(), c, half);
      }
      h.p1_world = W(c);
      h.mp_world = h.p1_world;
      h.ends_world = std::array<Vector3d, 2>{W(c - 0.5 * len * along), W(c + 0.5 * len * along)};
      h.axis_world = world_from_f.linear() * along;
      h.proud_m = proud;
      h.length_m = len;
      break;
    }
  }
  h.v1_world = world_from_f.linear() * out_f;
  return h;
}

// Room shell around a wall at y = 0: floor, ceiling, side walls, wall behind the robot, and the
// room behind the wall. `wall_pieces` are boxes (lo, hi) of the front wall.
void BuildRoom(Builder& b, SynthRng& rng, double wall_height, double wall_thickness,
               const std::vector<std::pair<Vector3d, Vector3d>>& wall_pieces) {
  const Material wall_m = WallMaterial(rng);
  const int wall = b.AddPart(PartKind::kWall);
  for (const auto& [lo, hi] : wall_pieces) b.AabbBox(wall, lo, hi, wall_m);
  const double side_x = rng.Uniform(2.5, 4.5), behind_y = -rng.Uniform(4.0, 6.0);
  const double far_y = wall_thickness + rng.Uniform(2.0, 3.5);
  const Material room_m = WallMaterial(rng);
  b.AabbBox(wall, Vector3d(-side_x - 0.1, behind_y, 0), Vector3d(-side_x, 0, wall_height), room_m);
  b.AabbBox(wall, Vector3d(side_x, behind_y, 0), Vector3d(side_x + 0.1, 0, wall_height), room_m);
  b.AabbBox(wall, Vector3d(-side_x, behind_y - 0.1, 0), Vector3d(side_x, behind_y, wall_height), room_m);
  b.AabbBox(wall, Vector3d(-6, far_y, 0), Vector3d(6, far_y + 0.1, wall_height), WallMaterial(rng));
  const int floor = b.AddPart(PartKind::kFloor);
  b.AabbBox(floor, Vector3d(-6, behind_y - 0.1, -0.02), Vector3d(6, far_y + 0.1, 0), FloorMaterial(rng));
  const int ceiling = b.AddPart(PartKind::kCeiling);
  Material ceil_m = WallMaterial(rng);
  ceil_m.albedo = SrgbToLinear(Rgb(0.95, 0.95, 0.94));
  b.AabbBox(ceiling, Vector3d(-6, behind_y - 0.1, wall_height), Vector3d(6, far_y + 0.1, wall_height + 0.02), ceil_m);
  // Skirting boards along the front wall, for texture at laser height.
  if (rng.Bernoulli(0.6)) {
    Material skirt = Paint(rng, Rgb(0.9, 0.9, 0.88));
    for (const auto& [lo, hi] : wall_pieces)
      if (lo.z() <= 0.0 && hi.x() - lo.x() > 0.3)
        b.AabbBox(wall, Vector3d(lo.x(), -0.012, 0), Vector3d(hi.x(), 0, 0.08), skirt);
  }
}

// Door scene. Returns nothing; fills scene fronts/handles (target first).
void BuildDoor(Builder& b, SynthRng& rng, const SceneOptions& opt, double opening, bool single_frame,
               bool force_pull) {
  Scene& s = b.scene;
  const double W = rng.Uniform(0.75, 1.0), H = rng.Uniform(2.0, 2.1), T = 0.04;
  const double wall_t = rng.Uniform(0.12, 0.2), wall_h = rng.Uniform(2.5, 2.9);
  const double gap = 0.003, bottom_gap = 0.008;
  const double Wo = W + 2 * gap, Ho = H + bottom_gap + gap;
  const double recess = rng.Uniform(0.0, 0.02);
  const bool hinge_left = rng.Bernoulli(0.5);
  const bool pull = force_pull || rng.Bernoulli(0.5);
  double angle = opening;
  if (single_frame) {
    const bool closed = rng.Bernoulli(0.2);
    const double a = rng.Uniform(0.0, opt.max_open_angle_rad);
    angle = closed ? 0.0 : a;
  }
  BuildRoom(b, rng, wall_h, wall_t,
            {{Vector3d(-5, 0, 0), Vector3d(-Wo / 2, wall_t, wall_h)},
             {Vector3d(Wo / 2, 0, 0), Vector3d(5, wall_t, wall_h)},
             {Vector3d(-Wo / 2, 0, Ho), Vector3d(Wo / 2, wall_t, wall_h)}});
  // Casing on the robot's side.
  const int casing = b.AddPart(PartKind::kCasing);
  const double cw = rng.Uniform(0.05, 0.09), cp = rng.Uniform(0.01, 0.02);
  const Material casing_m = rng.Bernoulli(0.6) ? Paint(rng, Rgb(0.93, 0.93, 0.9)) : Wood(rng);
  b.AabbBox(casing, Vector3d(-Wo / 2 - cw, -cp, 0), Vector3d(-Wo / 2, 0, Ho + cw), casing_m);
  b.AabbBox(casing, Vector3d(Wo / 2, -cp, 0), Vector3d(Wo / 2 + cw, 0, Ho + cw), casing_m);
  b.AabbBox(casing, Vector3d(-Wo / 2, -cp, Ho), Vector3d(Wo / 2, 0, Ho + cw), casing_m);

  // Leaf frame L: origin on the hinge axis at floor height; x toward the latch (sigma), y into the wall.
  const double sigma = hinge_left ? 1.0 : -1.0;
  const double hinge_x = hinge_left ? -W / 2 : W / 2;
  const double hinge_y = pull ? recess : recess + T;
  const double face_y = pull ? 0.0 : -T;  // handle-side face in L
  const double turn_sign = (hinge_left ? -1.0 : 1.0) * (pull ? 1.0 : -1.0);
  const Isometry3d world_from_l = Pose(RotZ(turn_sign * angle), Vector3d(hinge_x, hinge_y, 0));

  FrontTruth f;
  f.kind = PartKind::kDoorLeaf;
  f.part = b.AddPart(PartKind::kDoorLeaf, 0);
  f.hinged = true;
  f.hinge_point_world = Vector3d(hinge_x, hinge_y, 0);
  f.hinge_side = hinge_left ? "left" : "right";
  f.opens_toward_camera = pull;
  f.angle_rad = angle;
  f.width_m = W;
  f.height_m = H;
  f.thickness_m = T;
  const Material leaf_m = DoorMaterial(rng);
  const double yc = face_y + T / 2;
  const double z0 = bottom_gap;
  auto leaf_box = [&](double x_lo, double x_hi, double z_lo, double z_hi, const Material& m) {
    // x in "latch units": 0 = hinge edge, W = latch edge.
    const Vector3d c(sigma * 0.5 * (x_lo + x_hi), yc, 0.5 * (z_lo + z_hi));
    const Vector3d half(0.5 * (x_hi - x_lo), T / 2, 0.5 * (z_hi - z_lo));
    const Vector3d tex_offset(c.x() - sigma * W / 2, 0, c.z());
    f.primitives.push_back(b.Add(Shape::kBox, f.part, Pose(world_from_l.linear(), world_from_l * c), half, m, tex_offset));
  };
  const double handle_h = rng.Uniform(0.85, 1.10);
  f.glass = rng.Bernoulli(opt.glass_probability);
  if (f.glass) {
    const double margin = rng.Uniform(0.13, 0.18);
    const double g_lo = std::max(handle_h + rng.Uniform(0.15, 0.3), 1.2), g_hi = H - rng.Uniform(0.12, 0.2);
    leaf_box(0, W, z0, z0 + g_lo, leaf_m);
    leaf_box(0, W, z0 + g_hi, z0 + H, leaf_m);
    leaf_box(0, margin, z0 + g_lo, z0 + g_hi, leaf_m);
    leaf_box(W - margin, W, z0 + g_lo, z0 + g_hi, leaf_m);
    const Vector3d c(sigma * W / 2, yc, z0 + 0.5 * (g_lo + g_hi));
    f.primitives.push_back(b.Add(Shape::kBox, f.part, Pose(world_from_l.linear(), world_from_l * c),
                                 Vector3d(W / 2 - margin, 0.004, 0.5 * (g_hi - g_lo)), GlassMaterial()));
  } else {
    leaf_box(0, W, z0, z0 + H, leaf_m);
  }
  f.face_corners_world = {world_from_l * Vector3d(0, face_y, z0), world_from_l * Vector3d(sigma * W, face_y, z0),
                          world_from_l * Vector3d(sigma * W, face_y, z0 + H), world_from_l * Vector3d(0, face_y, z0 + H)};
  f.outward_normal_world = world_from_l.linear() * Vector3d(0, -1, 0);
  s.fronts.push_back(f);

  // Handle near the latch edge.
  HandleSpec spec;
  const double u = rng.Uniform(0, 1);
  spec.type = u < 0.6 ? HandleType::kLever : (u < 0.8 ? HandleType::kKnob : HandleType::kBar);
  spec.vertical_bar = true;
  const double backset = spec.type == HandleType::kBar ? rng.Uniform(0.055, 0.075) : rng.Uniform(0.06, 0.075);
  spec.anchor_in_f = Vector3d(sigma * (W - backset), face_y, handle_h);
  // Keyhole escutcheon below levers and knobs (part of the leaf).
  const Isometry3d world_from_f = world_from_l;
  HandleTruth h = BuildHandle(b, rng, world_from_f, spec, static_cast<int>(-sigma), 0);
  s.handles.push_back(h);
  if (spec.type != HandleType::kBar && rng.Bernoulli(0.5)) {
    const Vector3d c(sigma * (W - backset), face_y - 0.003, handle_h - rng.Uniform(0.07, 0.09));
    s.fronts[0].primitives.push_back(b.Add(Shape::kCylinder, f.part, Pose(world_from_l.linear() * ZAlongY(), world_from_l * c),
                                           Vector3d(0.014, 0.014, 0.003), MetalMaterial(rng)));
  }
}

// Cabinet: floor-standing or wall-mounted, one or two hinged doors opening toward the robot.
// Appends a cabinet's or chest's fronts and handles to the scene with the target front first,
// linking each handle, front and their parts by front index.
void AppendFronts(Scene& s, std::vector<FrontTruth>& fronts, std::vector<HandleTruth>& handles, int target) {
  if (target != 0) {
    std::swap(fronts[0], fronts[target]);
    std::swap(handles[0], handles[target]);
  }
  for (std::size_t i = 0; i < fronts.size(); ++i) {
    handles[i].front = static_cast<int>(i);
    s.parts[handles[i].part].front = static_cast<int>(i);
    s.parts[fronts[i].part].front = static_cast<int>(i);
  }
  s.fronts.insert(s.fronts.end(), fronts.begin(), fronts.end());
  s.handles.insert(s.handles.end(), handles.begin(), handles.end());
}

void BuildCabinet(Builder& b, SynthRng& rng, const SceneOptions& opt, double opening, bool single_frame) {
  Scene& s = b.scene;
  const double wall_t = rng.Uniform(0.12, 0.2), wall_h = rng.Uniform(2.5, 2.9);
  BuildRoom(b, rng, wall_h, wall_t, {{Vector3d(-5, 0, 0), Vector3d(5, wall_t, wall_h)}});
  const bool wall_mounted = rng.Bernoulli(0.4);
  const int n = rng.Bernoulli(0.5) ? 2 : 1;
  const double wd = rng.Uniform(0.35, 0.6);
  const double tp = 0.018, td = 0.019, gap = 0.003;
  const double width = n * wd + 2 * gap;
  const double height = wall_mounted ? rng.Uniform(0.5, 0.8) : rng.Uniform(0.65, 0.9);
  const double bottom = wall_mounted ? rng.Uniform(1.3, 1.55) : rng.Uniform(0.08, 0.11);
  const double depth = wall_mounted ? rng.Uniform(0.3, 0.38) : rng.Uniform(0.4, 0.6);
  const double xc = rng.Uniform(-0.5, 0.5);
  const int body = b.AddPart(PartKind::kFurniture);
  const Material body_m = rng.Bernoulli(0.5) ? Paint(rng, Rgb(0.92, 0.92, 0.9)) : Wood(rng);
  Material inner_m = body_m;
  inner_m.albedo *= 0.8f;
  const double x0 = xc - width / 2, x1 = xc + width / 2, y0 = -depth, z0 = bottom, z1 = bottom + height;
  b.AabbBox(body, Vector3d(x0, y0, z0), Vector3d(x0 + tp, 0, z1), body_m);
  b.AabbBox(body, Vector3d(x1 - tp, y0, z0), Vector3d(x1, 0, z1), body_m);
  b.AabbBox(body, Vector3d(x0, y0, z1 - tp), Vector3d(x1, 0, z1), body_m);
  b.AabbBox(body, Vector3d(x0, y0, z0), Vector3d(x1, 0, z0 + tp), body_m);
  b.AabbBox(body, Vector3d(x0, -tp, z0), Vector3d(x1, 0, z1), inner_m);
  b.AabbBox(body, Vector3d(x0 + tp, y0 + 0.02, z0 + height * 0.5), Vector3d(x1 - tp, -tp, z0 + height * 0.5 + tp), inner_m);
  if (!wall_mounted) {
    b.AabbBox(body, Vector3d(x0 + 0.01, y0 + 0.05, 0), Vector3d(x1 - 0.01, 0, z0), inner_m);  // plinth
    if (rng.Bernoulli(0.7))
      b.AabbBox(body, Vector3d(x0 - 0.01, y0 - td - 0.03, z1), Vector3d(x1 + 0.01, 0, z1 + 0.03),
                rng.Bernoulli(0.5) ? Wood(rng) : Paint(rng, Rgb(0.3, 0.3, 0.3)));  // worktop
  }
  const Material door_m = rng.Bernoulli(0.5) ? body_m : DoorMaterial(rng);
  const int target = rng.UniformInt(0, n - 1);
  const double handle_type_u = rng.Uniform(0, 1);
  const HandleType type = handle_type_u < 0.5 ? HandleType::kBar : HandleType::kKnob;
  const bool vertical = handle_type_u < 0.4;
  const double latch_inset = rng.Uniform(0.03, 0.05);
  const double handle_z = wall_mounted ? z0 + rng.Uniform(0.06, 0.12) : z1 - rng.Uniform(0.06, 0.12);
  std::vector<FrontTruth> fronts;
  std::vector<HandleTruth> handles;
  for (int i = 0; i < n; ++i) {
    const bool hinge_left = (n == 2) ? (i == 0) : rng.Bernoulli(0.5);
    const double sigma = hinge_left ? 1.0 : -1.0;
    const double door_x0 = x0 + gap + i * wd, door_x1 = door_x0 + wd - gap;
    const double hinge_x = hinge_left ? door_x0 : door_x1;
    const double w = door_x1 - door_x0, hgt = height - 2 * gap;
    const double hinge_y = y0 - gap - td;  // front face (pull: hinge on the front face edge)
    double angle = (i == target) ? opening : 0.0;
    if (single_frame) angle = rng.Bernoulli(i == target ? 0.75 : 0.35) ? rng.Uniform(0.0, opt.max_open_angle_rad) : 0.0;
    const double turn_sign = hinge_left ? -1.0 : 1.0;
    const Isometry3d world_from_l = Pose(RotZ(turn_sign * angle), Vector3d(hinge_x, hinge_y, 0));
    FrontTruth f;
    f.kind = PartKind::kCabinetDoor;
    f.part = b.AddPart(PartKind::kCabinetDoor, i);
    f.hinge_point_world = Vector3d(hinge_x, hinge_y, 0);
    f.hinge_side = hinge_left ? "left" : "right";
    f.opens_toward_camera = true;
    f.angle_rad = angle;
    f.width_m = w;
    f.height_m = hgt;
    f.thickness_m = td;
    const double zb = z0 + gap;
    const Vector3d c(sigma * w / 2, td / 2, zb + hgt / 2);
    f.primitives.push_back(b.Add(Shape::kBox, f.part, Pose(world_from_l.linear(), world_from_l * c),
                                 Vector3d(w / 2, td / 2, hgt / 2), door_m, Vector3d(0, 0, c.z())));
    f.face_corners_world = {world_from_l * Vector3d(0, 0, zb), world_from_l * Vector3d(sigma * w, 0, zb),
                            world_from_l * Vector3d(sigma * w, 0, zb + hgt), world_from_l * Vector3d(0, 0, zb + hgt)};
    f.outward_normal_world = world_from_l.linear() * Vector3d(0, -1, 0);
    HandleSpec spec;
    spec.type = type;
    spec.vertical_bar = vertical;
    const bool horizontal_bar = type == HandleType::kBar && !vertical;
    const double hx = horizontal_bar ? std::max(0.5 * w, w - 0.16) : w - latch_inset;
    double hz = handle_z;
    if (type == HandleType::kBar && vertical) hz += wall_mounted ? 0.1 : -0.1;
    spec.anchor_in_f = Vector3d(sigma * hx, 0, hz);
    const int fi = static_cast<int>(fronts.size());
    fronts.push_back(f);
    handles.push_back(BuildHandle(b, rng, world_from_l, spec, static_cast<int>(-sigma), fi));
  }
  AppendFronts(s, fronts, handles, target);
}

// Chest of drawers against the wall.
void BuildDrawers(Builder& b, SynthRng& rng, const SceneOptions& opt, double opening, bool single_frame) {
  Scene& s = b.scene;
  const double wall_t = rng.Uniform(0.12, 0.2), wall_h = rng.Uniform(2.5, 2.9);
  BuildRoom(b, rng, wall_h, wall_t, {{Vector3d(-5, 0, 0), Vector3d(5, wall_t, wall_h)}});
  const double width = rng.Uniform(0.5, 1.0), height = rng.Uniform(0.6, 1.1), depth = rng.Uniform(0.4, 0.55);
  const int n = rng.UniformInt(2, 4);
  const double plinth = rng.Uniform(0.05, 0.09), tp = 0.018, tf = 0.02, gap = 0.003;
  const double xc = rng.Uniform(-0.5, 0.5);
  const double x0 = xc - width / 2, x1 = xc + width / 2, y0 = -depth, z1 = plinth + height;
  const int body = b.AddPart(PartKind::kFurniture);
  const Material body_m = rng.Bernoulli(0.5) ? Paint(rng, Rgb(0.9, 0.9, 0.88)) : Wood(rng);
  Material inner_m = body_m;
  inner_m.albedo *= 0.55f;
  b.AabbBox(body, Vector3d(x0, y0, 0), Vector3d(x0 + tp, 0, z1), body_m);
  b.AabbBox(body, Vector3d(x1 - tp, y0, 0), Vector3d(x1, 0, z1), body_m);
  b.AabbBox(body, Vector3d(x0, y0 - tf - 0.01, z1), Vector3d(x1, 0, z1 + tp), body_m);
  b.AabbBox(body, Vector3d(x0 + tp, y0 + 0.03, 0), Vector3d(x1 - tp, 0, plinth), inner_m);
  b.AabbBox(body, Vector3d(x0 + tp, -tp, plinth), Vector3d(x1 - tp, 0, z1), inner_m);
  const Material front_m = rng.Bernoulli(0.5) ? body_m : DoorMaterial(rng);
  Material box_m = Paint(rng, Rgb(0.8, 0.75, 0.65));
  const double fh = height / n;
  const int target = rng.UniformInt(0, n - 1);
  const bool knobs = rng.Bernoulli(0.3);
  std::vector<FrontTruth> fronts;
  std::vector<HandleTruth> handles;
  for (int i = 0; i < n; ++i) {
    const double zb = plinth + i * fh + gap, zt = plinth + (i + 1) * fh - gap;
    const double xa = x0 + gap, xb = x1 - gap;
    double out = (i == target) ? opening : 0.0;
    if (single_frame) out = rng.Bernoulli(i == target ? 0.75 : 0.25) ? rng.Uniform(0.0, opt.max_drawer_open_m) : 0.0;
    const double face_world_y = y0 - tf - out;
    const Isometry3d world_from_f = Pose(Eigen::Matrix3d::Identity(), Vector3d(xa, face_world_y, 0));
    FrontTruth f;
    f.kind = PartKind::kDrawerFront;
    f.part = b.AddPart(PartKind::kDrawerFront, i);
    f.hinged = false;
    f.opening_m = out;
    f.width_m = xb - xa;
    f.height_m = zt - zb;
    f.thickness_m = tf;
    const Vector3d c((xb - xa) / 2, tf / 2, 0.5 * (zb + zt));
    f.primitives.push_back(b.Add(Shape::kBox, f.part, world_from_f * Isometry3d(Eigen::Translation3d(c)),
                                 Vector3d((xb - xa) / 2, tf / 2, (zt - zb) / 2), front_m, Vector3d(c.x(), 0, c.z())));
    // Drawer box behind the front (shows when pulled out).
    const double box_depth = depth * 0.85;
    f.primitives.push_back(b.AabbBox(f.part, Vector3d(x0 + tp + 0.006, face_world_y + tf, zb + 0.02),
                                     Vector3d(x1 - tp - 0.006, face_world_y + tf + box_depth, zt - 0.035), box_m));
    f.face_corners_world = {world_from_f * Vector3d(0, 0, zb), world_from_f * Vector3d(xb - xa, 0, zb),
                            world_from_f * Vector3d(xb - xa, 0, zt), world_from_f * Vector3d(0, 0, zt)};
    f.outward_normal_world = -Vector3d::UnitY();
    HandleSpec spec;
    spec.type = knobs ? HandleType::kKnob : HandleType::kBar;
    spec.vertical_bar = false;
    spec.anchor_in_f = Vector3d((xb - xa) / 2, 0, zb + (zt - zb) * (fh > 0.25 ? 0.7 : 0.5));
    const int fi = static_cast<int>(fronts.size());
    fronts.push_back(f);
    handles.push_back(BuildHandle(b, rng, world_from_f, spec, 0, fi));
  }
  AppendFronts(s, fronts, handles, target);
}

// Hand-like blob (palm + four fingers + thumb) in front of part of the handle.
void BuildHand(Builder& b, SynthRng& rng, const HandleTruth& h, const Vector3d& camera_world, double phase) {
  const int part = b.AddPart(PartKind::kHand);
  const Material skin = SkinMaterial(rng);
  const Vector3d along = h.axis_world.value_or(Vector3d::UnitX());
  Vector3d centre = h.p1_world + (phase - 0.5) * 0.04 * along;
  if (h.ends_world) centre = (*h.ends_world)[0] + phase * ((*h.ends_world)[1] - (*h.ends_world)[0]);
  // Between the handle and the camera, close to the handle.
  const Vector3d to_cam = (camera_world - centre).normalized();
  const Vector3d palm_c = centre + to_cam * rng.Uniform(0.05, 0.08) + Vector3d(0, 0, rng.Uniform(0.0, 0.04));
  Eigen::Matrix3d R;
  const Vector3d z = to_cam, x = Vector3d::UnitZ().cross(z).normalized(), y = z.cross(x);
  R.col(0) = x;
  R.col(1) = y;
  R.col(2) = z;
  const double rot = rng.Uniform(-0.5, 0.5);
  R = R * Eigen::AngleAxisd(rot, Vector3d::UnitZ()).toRotationMatrix();
  b.Add(Shape::kEllipsoid, part, Pose(R, palm_c), Vector3d(0.045, 0.05, 0.02), skin);
  for (int k = 0; k < 4; ++k) {
    const Vector3d fc = palm_c + R * Vector3d(-0.03 + 0.02 * k, -0.075 - 0.005 * (k % 2), 0.0);
    b.Add(Shape::kEllipsoid, part, Pose(R, fc), Vector3d(0.009, 0.035, 0.009), skin);
  }
  b.Add(Shape::kEllipsoid, part, Pose(R * Eigen::AngleAxisd(0.9, Vector3d::UnitZ()).toRotationMatrix(),
                                      palm_c + R * Vector3d(0.055, -0.01, 0.005)),
        Vector3d(0.011, 0.035, 0.011), skin);
}

void AddLights(Scene& s, SynthRng& rng) {
  const float amb = float(rng.Uniform(0.18, 0.38));
  const float amb_g = amb * float(rng.Uniform(0.95, 1.02));
  const float amb_b = amb * float(rng.Uniform(0.9, 1.05));
  s.ambient_rgb = Vector3f(amb, amb_g, amb_b);
  const int n = rng.UniformInt(1, 2);
  for (int i = 0; i < n; ++i) {
    Light l;
    const double lx = rng.Uniform(-2.0, 2.0);
    const double ly = rng.Uniform(-3.0, -0.6);
    const double lz = rng.Uniform(2.0, 2.5);
    l.position_world = Vector3d(lx, ly, lz);
    const float k = float(rng.Uniform(0.6, 1.1) / n);
    const float kg = k * float(rng.Uniform(0.92, 1.0));
    const float kb = k * float(rng.Uniform(0.8, 1.0));
    l.rgb = Vector3f(k, kg, kb);
    s.lights.push_back(l);
  }
  s.background_rgb = Vector3f::Constant(float(rng.Uniform(0.05, 0.2)));
}

SceneKind PickKind(SceneKind kind, SynthRng& rng) {
  if (kind != SceneKind::kMixed) return kind;
  const double u = rng.Uniform(0, 1);
  return u < 0.5 ? SceneKind::kDoor : (u < 0.75 ? SceneKind::kCabinet : SceneKind::kDrawer);
}

// Builds the geometry of one layout (same rng state => same layout) at a given opening.
void BuildLayout(Scene& s, SceneKind kind, std::uint64_t layout_seed, const SceneOptions& opt, double opening,
                 bool single_frame, bool force_pull) {
  SynthRng rng(layout_seed, kLayoutStream, 1);
  Builder b{s};
  s.kind = kind;
  switch (kind) {
    case SceneKind::kDoor: BuildDoor(b, rng, opt, opening, single_frame, force_pull); break;
    case SceneKind::kCabinet: BuildCabinet(b, rng, opt, opening, single_frame); break;
    case SceneKind::kDrawer: BuildDrawers(b, rng, opt, opening, single_frame); break;
    case SceneKind::kMixed: break;
  }
  AddLights(s, rng);
}

// How far inside the left image p_world projects: the distance to the nearest image border, pixels
// (negative outside; -1e9 behind the camera).
double InsideMarginPx(const SynthRig& rig, const Isometry3d& world_from_base, const Vector3d& p_world) {
  const Vector3d p = rig.CameraFromWorld(world_from_base) * p_world;
  if (p.z() < 0.2) return -1e9;
  const auto uv = rig.rig.left.Project(p);
  if (!uv) return -1e9;
  return std::min({uv->x(), uv->y(), rig.rig.left.width - 1 - uv->x(), rig.rig.left.height - 1 - uv->y()});
}

bool ProjectsInside(const SynthRig& rig, const Isometry3d& world_from_base, const Vector3d& p_world, double margin) {
  return InsideMarginPx(rig, world_from_base, p_world) > margin;
}

Isometry3d BasePose(const Vector3d& cam_xy, double yaw) {
  return Pose(RotZ(yaw), Vector3d(cam_xy.x(), cam_xy.y(), 0.0));
}

// True when a camera at cam_xy (floor plane) stays clear of the fronts: in front of furniture,
// and away from the leaf as it stands (`sweep` false) or from the whole disc it sweeps while
// opening toward the camera (`sweep` true, sequences).
bool ClearOfSweep(const Scene& s, const Vector3d& cam_xy, bool sweep) {
  if (cam_xy.y() > -0.25) return false;
  const Eigen::Vector2d c(cam_xy.x(), cam_xy.y());
  for (const FrontTruth& f : s.fronts) {
    const double face_y = f.face_corners_world[0].y();
    if (f.kind != PartKind::kDoorLeaf && cam_xy.y() > std::min(face_y, -0.3) - 0.35) return false;
    if (!f.hinged || !f.opens_toward_camera) continue;
    const Eigen::Vector2d a = f.face_corners_world[0].head<2>(), b = f.face_corners_world[1].head<2>();
    if (sweep) {
      if ((c - f.hinge_point_world.head<2>()).norm() < f.width_m + 0.25) return false;
    } else {
      const double t = std::clamp((c - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
      if ((c - (a + t * (b - a))).norm() < 0.3) return false;
    }
  }
  return true;
}

}  // namespace

SceneKind ParseSceneKind(const std::string& name) {
  if (name == "door") return SceneKind::kDoor;
  if (name == "cabinet") return SceneKind::kCabinet;
  if (name == "drawer") return SceneKind::kDrawer;
  if (name == "mixed") return SceneKind::kMixed;
  throw std::invalid_argument("unknown scene kind '" + name + "' (expected door, cabinet, drawer or mixed)");
}

std::string SceneKindName(SceneKind kind) {
  switch (kind) {
    case SceneKind::kDoor: return "door";
    case SceneKind::kCabinet: return "cabinet";
    case SceneKind::kDrawer: return "drawer";
    case SceneKind::kMixed: return "mixed";
  }
  return "?";
}

std::string HandleTypeName(HandleType type) {
  switch (type) {
    case HandleType::kLever: return "lever";
    case HandleType::kKnob: return "knob";
    case HandleType::kBar: return "bar";
  }
  return "?";
}

void SceneOptions::Validate() const {
  auto finite = [](double v) { return std::isfinite(v); };
  if (!finite(min_distance_m) || min_distance_m < 0.3) Bad("min_distance_m", "must be >= 0.3 m");
  if (!finite(max_distance_m) || max_distance_m < min_distance_m) Bad("max_distance_m", "must be >= min_distance_m");
  if (max_distance_m > 6.0) Bad("max_distance_m", "must be <= 6 m");
  if (!finite(max_yaw_rad) || max_yaw_rad < 0 || max_yaw_rad > 1.2) Bad("max_yaw_rad", "must be in [0, 1.2] rad");
  if (!finite(max_open_angle_rad) || max_open_angle_rad < 0 || max_open_angle_rad > 1.6)
    Bad("max_open_angle_rad", "must be in [0, 1.6] rad");
  if (!finite(max_drawer_open_m) || max_drawer_open_m < 0 || max_drawer_open_m > 0.4)
    Bad("max_drawer_open_m", "must be in [0, 0.4] m");
  if (!(glass_probability >= 0 && glass_probability <= 1)) Bad("glass_probability", "must be in [0, 1]");
  if (!(hand_probability >= 0 && hand_probability <= 1)) Bad("hand_probability", "must be in [0, 1]");
}

void SequenceOptions::Validate() const {
  if (!(final_angle_rad >= 0 && final_angle_rad <= 1.75)) Bad("final_angle_rad", "must be in [0, 1.75] rad");
  if (!(final_drawer_open_m >= 0 && final_drawer_open_m <= 0.4)) Bad("final_drawer_open_m", "must be in [0, 0.4] m");
  if (!(hand_begin >= 0 && hand_begin <= hand_end && hand_end <= 1)) Bad("hand_begin/hand_end", "need 0 <= begin <= end <= 1");
  if (!(covered_begin >= 0 && covered_begin <= covered_end && covered_end <= 1))
    Bad("covered_begin/covered_end", "need 0 <= begin <= end <= 1");
  if (!(min_bearing_rad >= 0 && min_bearing_rad <= max_bearing_rad && max_bearing_rad <= 1.2))
    Bad("min_bearing_rad/max_bearing_rad", "need 0 <= min <= max <= 1.2 rad");
  if (!(camera_motion_probability >= 0 && camera_motion_probability <= 1))
    Bad("camera_motion_probability", "must be in [0, 1]");
  if (!(min_camera_distance_m >= 0.3 && min_camera_distance_m <= max_camera_distance_m && max_camera_distance_m <= 6.0))
    Bad("min_camera_distance_m/max_camera_distance_m", "need 0.3 <= min <= max <= 6 m");
  if (!(frame_rate_hz > 0 && std::isfinite(frame_rate_hz))) Bad("frame_rate_hz", "must be > 0");
  if (!(hand_sigma_m >= 0 && std::isfinite(hand_sigma_m))) Bad("hand_sigma_m", "must be >= 0");
}

Scene MakeScene(const SceneOptions& options, const SequenceOptions& sequence, const SynthRig& rig, std::uint64_t seed,
                int frame, int frame_count) {
  options.Validate();
  sequence.Validate();
  if (frame_count < 1 || frame < 0 || frame >= frame_count)
    throw std::invalid_argument("MakeScene: frame " + std::to_string(frame) + " outside [0, " +
                                std::to_string(frame_count) + ")");
  Scene s;
  if (!sequence.enabled) {
    SynthRng rng(seed, kLayoutStream, 1000 + static_cast<std::uint64_t>(frame));
    const SceneKind kind = PickKind(options.kind, rng);
    const std::uint64_t layout_seed = rng.Next();
    BuildLayout(s, kind, layout_seed, options, 0.0, true, false);
    // Robot pose: look at the target handle from a sampled distance and direction.
    const Vector3d target = s.handles.front().p1_world;
    Isometry3d best = BasePose(Vector3d(target.x(), target.y() - 1.5, 0), M_PI / 2);
    for (int attempt = 0; attempt < 200; ++attempt) {
      const double dist = rng.Uniform(options.min_distance_m, options.max_distance_m);
      const double alpha = rng.Uniform(-options.max_yaw_rad, options.max_yaw_rad);
      const Vector3d dir(std::sin(alpha), std::cos(alpha), 0);
      const Vector3d cam_xy = Vector3d(target.x(), target.y(), 0) - dist * dir;
      const double half_fov = std::atan2(0.5 * rig.rig.left.width, rig.rig.left.fx);
      const double yaw = M_PI / 2 - alpha + rng.Uniform(-0.45, 0.45) * half_fov;
      const Isometry3d pose = BasePose(cam_xy, yaw);
      if (!ClearOfSweep(s, cam_xy, false)) continue;
      best = pose;
      if (ProjectsInside(rig, pose, target, 25.0)) break;
    }
    s.world_from_base = best;
    if (rng.Bernoulli(options.hand_probability)) {
      Builder b{s};
      BuildHand(b, rng, s.handles.front(), rig.CameraFromWorld(best).inverse().translation(), rng.Uniform(0.2, 0.8));
      s.events.push_back("hand");
    }
    return s;
  }

  // Sequence: one layout, one robot path; the target front opens from 0 to the final value.
  SynthRng seq(seed, kSequenceStream, 0);
  const SceneKind kind = PickKind(options.kind, seq);
  const std::uint64_t layout_seed = seq.Next();
  const double final_open = kind == SceneKind::kDrawer ? sequence.final_drawer_open_m : sequence.final_angle_rad;
  const double tau = frame_count > 1 ? static_cast<double>(frame) / (frame_count - 1) : 0.0;
  const double ease = tau * tau * (3.0 - 2.0 * tau);
  Scene closed, open_end;
  BuildLayout(closed, kind, layout_seed, options, 0.0, false, true);
  BuildLayout(open_end, kind, layout_seed, options, final_open, false, true);
  BuildLayout(s, kind, layout_seed, options, final_open * ease, false, true);
  const Vector3d start = closed.handles.front().p1_world, end = open_end.handles.front().p1_world;
  const FrontTruth& f0 = closed.fronts.front();
  // Stand on the latch side (so that the opening leaf hides its handle at large angles).
  const double latch_side = f0.hinge_side == "left" ? 1.0 : (f0.hinge_side == "right" ? -1.0 : 0.0);
  const Vector3d aim0 = 0.5 * (start + end);
  Isometry3d pose0 = BasePose(Vector3d(aim0.x(), aim0.y() - 1.6, 0), M_PI / 2);
  Vector3d drift = Vector3d::Zero();
  double yaw_drift = 0.0;
  const bool moving = seq.Bernoulli(sequence.camera_motion_probability);
  double best_score = -std::numeric_limits<double>::infinity();
  Vector3d best_drift = Vector3d::Zero();
  double best_yaw_drift = 0.0;
  const double d_lo = std::max(options.min_distance_m, sequence.min_camera_distance_m);
  const double d_hi = std::max(options.max_distance_m, sequence.max_camera_distance_m);
  for (int attempt = 0; attempt < 600; ++attempt) {
    // After 300 placements none of which frames the handle (a handle far below a high camera
    // cannot be seen from the closest distances), stand farther back, up to 1.5 m beyond the range.
    const double widen = attempt < 300 ? 0.0 : 1.5 * (attempt - 299) / 300.0;
    const double dist = attempt < 300 ? seq.Uniform(d_lo, d_hi) : seq.Uniform(d_hi, d_hi + widen);
    const double alpha = latch_side == 0.0 ? seq.Uniform(-options.max_yaw_rad, options.max_yaw_rad)
                                           : -latch_side * seq.Uniform(sequence.min_bearing_rad, sequence.max_bearing_rad);
    const Vector3d dir(std::sin(alpha), std::cos(alpha), 0);
    const Vector3d cam_xy = Vector3d(start.x(), start.y(), 0) - dist * dir;
    const Vector3d to_aim = aim0 - cam_xy;
    const Isometry3d pose = BasePose(cam_xy, std::atan2(to_aim.y(), to_aim.x()));
    const double drift_x = seq.Uniform(-0.15, 0.15);
    const double drift_y = -seq.Uniform(0.0, 0.25);
    drift = moving ? Vector3d(drift_x, drift_y, 0) : Vector3d::Zero();
    const double yaw_d = seq.Uniform(-0.08, 0.08);
    yaw_drift = moving ? yaw_d : 0.0;
    if (!ClearOfSweep(open_end, cam_xy, true) || !ClearOfSweep(open_end, cam_xy + drift, true)) continue;
    const Isometry3d pose_end = BasePose(cam_xy + drift, std::atan2(to_aim.y(), to_aim.x()) + yaw_drift);
    const double m_start = InsideMarginPx(rig, pose, start), m_end = InsideMarginPx(rig, pose_end, end);
    if (m_start > 40.0 && m_end > 10.0) {
      pose0 = pose, best_drift = drift, best_yaw_drift = yaw_drift;
      break;
    }
    // No placement frames the handle yet: keep the one that comes closest (a handle far below a
    // high camera, say), so the sequence still shows as much of it as the distance range allows.
    const double score = std::min(m_start - 40.0, m_end - 10.0);
    if (score > best_score) best_score = score, pose0 = pose, best_drift = drift, best_yaw_drift = yaw_drift;
  }
  drift = best_drift;
  yaw_drift = best_yaw_drift;
  const double yaw0 = std::atan2(pose0.linear()(1, 0), pose0.linear()(0, 0));
  s.world_from_base = BasePose(pose0.translation() + ease * drift, yaw0 + ease * yaw_drift);
  const bool events = sequence.events && frame_count >= 10;
  const auto in = [&](double b, double e) {
    return frame >= static_cast<int>(std::floor(b * frame_count)) && frame < static_cast<int>(std::floor(e * frame_count));
  };
  if (events && in(sequence.hand_begin, sequence.hand_end)) {
    SynthRng hand_rng(seed, kSequenceStream, 77);  // same hand throughout the interval
    const double span = std::max(1.0, (sequence.hand_end - sequence.hand_begin) * frame_count);
    const double local = (frame - std::floor(sequence.hand_begin * frame_count)) / span;
    Builder b{s};
    BuildHand(b, hand_rng, s.handles.front(), rig.CameraFromWorld(s.world_from_base).inverse().translation(),
              0.15 + 0.7 * local);
    s.events.push_back("hand");
  }
  if (events && in(sequence.covered_begin, sequence.covered_end)) {
    s.cameras_covered = true;
    SynthRng cover_rng(seed, kSequenceStream, 78);
    s.cover_level = float(cover_rng.Bernoulli(0.5) ? cover_rng.Uniform(0.0, 0.03) : cover_rng.Uniform(0.15, 0.35));
    s.events.push_back("covered");
  }
  return s;
}

}  // namespace ajar::synth
