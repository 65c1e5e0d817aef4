#include "ajar/synth/render.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "ajar/synth/random.hpp"

namespace ajar::synth {

namespace {

using Eigen::Isometry3d;
using Eigen::Matrix3d;
using Eigen::Vector3d;
using Eigen::Vector3f;

constexpr double kNearM = 0.02;  // camera rays start here (z, metres)
constexpr int kTile = 16;

[[noreturn]] void Bad(const std::string& field, const std::string& why) {
  throw std::invalid_argument("synth render option " + field + ": " + why);
}

// ---- procedural textures -------------------------------------------------------------------

inline std::uint32_t Hash(int x, int y, std::uint32_t seed) {
  std::uint32_t h = seed ^ (static_cast<std::uint32_t>(x) * 0x8da6b343u) ^ (static_cast<std::uint32_t>(y) * 0xd8163841u);
  h ^= h >> 13;
  h *= 0x5bd1e995u;
  h ^= h >> 15;
  return h;
}
inline float Lattice(int x, int y, std::uint32_t seed) { return static_cast<float>(Hash(x, y, seed) & 0xffffu) * (1.0f / 65535.0f); }
inline float ValueNoise(float x, float y, std::uint32_t seed) {
  const float fx0 = std::floor(x), fy0 = std::floor(y);
  const int xi = static_cast<int>(fx0), yi = static_cast<int>(fy0);
  const float fx = x - fx0, fy = y - fy0;
  const float sx = fx * fx * (3.0f - 2.0f * fx), sy = fy * fy * (3.0f - 2.0f * fy);
  const float a = Lattice(xi, yi, seed), b = Lattice(xi + 1, yi, seed);
  const float c = Lattice(xi, yi + 1, seed), d = Lattice(xi + 1, yi + 1, seed);
  return (a + (b - a) * sx) + ((c + (d - c) * sx) - (a + (b - a) * sx)) * sy;
}
inline Vector3f Mix(const Vector3f& a, const Vector3f& b, float t) { return a + (b - a) * t; }

Vector3f Albedo(const Material& m, const Vector3d& p) {
  const auto x = static_cast<float>(p.x()), y = static_cast<float>(p.y()), z = static_cast<float>(p.z());
  const std::uint32_t s = m.texture_seed;
  switch (m.texture) {
    case Texture::kPlain: return m.albedo;
    case Texture::kPaint: {
      const float a = x + 0.7f * y;
      const float v = 0.07f * (ValueNoise(a * 4.0f, z * 4.0f, s) - 0.5f) + 0.10f * (ValueNoise(a * 110.0f, z * 110.0f, s + 1) - 0.5f);
      return m.albedo * (1.0f + v);
    }
    case Texture::kWood: {
      const float a = x + 0.7f * y;
      // Growth rings (irregular spacing) plus fine fibres: no strong period, so stereo matches.
      const float w = a / m.texture_scale_m + 3.0f * ValueNoise(a * 2.0f, z * 0.25f, s) +
                      0.8f * ValueNoise(a * 9.0f, z * 0.7f, s + 1);
      const float ring = 0.5f + 0.5f * std::cos(6.2831853f * w);
      const float fine = ValueNoise(a * 120.0f, z * 5.0f, s + 2) + 0.5f * ValueNoise(a * 45.0f, z * 3.0f, s + 3);
      return Mix(m.albedo, m.albedo2, std::clamp(0.45f * ring * ring * ring + 0.3f * fine, 0.0f, 1.0f));
    }
    case Texture::kPlanks: {
      const float sc = m.texture_scale_m;
      const float jf = std::floor(y / sc);
      const int j = static_cast<int>(jf);
      const float xs = x + 3.0f * Lattice(j, 7, s);
      const float seam_u = xs / 1.4f - std::floor(xs / 1.4f);
      const float v = y / sc - jf;
      if (v < 0.02f || seam_u < 0.003f) return m.albedo2 * 0.5f;
      const int board = static_cast<int>(std::floor(xs / 1.4f));
      const float tint = 0.85f + 0.3f * Lattice(j, board, s + 3);
      const float w = y / 0.012f + 2.0f * ValueNoise(xs * 0.5f, y * 4.0f, s + j);
      const float ring = 0.5f + 0.5f * std::cos(6.2831853f * w);
      const float fine = ValueNoise(xs * 6.0f, y * 120.0f, s + 2);
      return Mix(m.albedo, m.albedo2, std::clamp(0.5f * ring * ring + 0.3f * fine, 0.0f, 1.0f)) * tint;
    }
    case Texture::kTiles: {
      const float sc = m.texture_scale_m;
      const float fx = x / sc - std::floor(x / sc), fy = y / sc - std::floor(y / sc);
      if (fx < 0.015f || fy < 0.015f) return m.albedo2;
      const int ix = static_cast<int>(std::floor(x / sc)), iy = static_cast<int>(std::floor(y / sc));
      const float tint = 0.9f + 0.2f * Lattice(ix, iy, s);
      return m.albedo * (tint + 0.08f * (ValueNoise(x * 60.0f, y * 60.0f, s + 1) - 0.5f));
    }
    case Texture::kSkin: {
      return m.albedo * (0.94f + 0.12f * ValueNoise((x + y) * 40.0f, z * 40.0f, s));
    }
  }
  return m.albedo;
}

// ---- camera-prepared primitives -------------------------------------------------------------

struct Prepared {
  Matrix3d R;      // local_from_camera rotation
  Vector3d o;      // camera centre in local coordinates
  Vector3d h;      // half extents
  Shape shape;
  bool glass;
  double zmin;     // smallest camera z of the primitive (>= near)
  int x0, y0, x1, y1;  // inclusive pixel rectangle
  int index;       // primitive index in the scene
};

inline double Intersect(const Prepared& p, const Vector3d& d, double t_min) {
  return IntersectLocal(p.shape, p.h, p.o, d, t_min);
}

// Projected pixel rectangle of a primitive's local bounding box, clipped to z >= near.
// Returns false when the box lies entirely behind the near plane or outside `limit`.
bool ScreenRect(Prepared& p, const PinholeCamera& cam, int lim_x0, int lim_y0, int lim_x1, int lim_y1) {
  std::array<Vector3d, 8> c;
  const Vector3d h = p.shape == Shape::kCylinder ? Vector3d(p.h.x(), p.h.x(), p.h.z()) : p.h;
  for (int i = 0; i < 8; ++i) {
    const Vector3d local((i & 1) ? h.x() : -h.x(), (i & 2) ? h.y() : -h.y(), (i & 4) ? h.z() : -h.z());
    c[i] = p.R.transpose() * (local - p.o);
  }
  double u0 = std::numeric_limits<double>::infinity(), v0 = u0, u1 = -u0, v1 = -u0, zmin = u0;
  int count = 0;
  auto add = [&](const Vector3d& q) {
    const double u = cam.fx * q.x() / q.z() + cam.cx, v = cam.fy * q.y() / q.z() + cam.cy;
    u0 = std::min(u0, u), u1 = std::max(u1, u), v0 = std::min(v0, v), v1 = std::max(v1, v);
    zmin = std::min(zmin, q.z());
    ++count;
  };
  for (const Vector3d& q : c)
    if (q.z() >= kNearM) add(q);
  static constexpr int kEdges[12][2] = {{0, 1}, {2, 3}, {4, 5}, {6, 7}, {0, 2}, {1, 3},
                                        {4, 6}, {5, 7}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};
  for (const auto& e : kEdges) {
    const Vector3d &a = c[e[0]], &b = c[e[1]];
    if ((a.z() < kNearM) != (b.z() < kNearM)) {
      const double t = (kNearM - a.z()) / (b.z() - a.z());
      Vector3d q = a + t * (b - a);
      q.z() = kNearM;
      add(q);
    }
  }
  if (count == 0) return false;
  const double big = 1e7;
  p.x0 = static_cast<int>(std::max<double>(lim_x0, std::floor(std::max(u0, -big)) - 1));
  p.y0 = static_cast<int>(std::max<double>(lim_y0, std::floor(std::max(v0, -big)) - 1));
  p.x1 = static_cast<int>(std::min<double>(lim_x1, std::ceil(std::min(u1, big)) + 1));
  p.y1 = static_cast<int>(std::min<double>(lim_y1, std::ceil(std::min(v1, big)) + 1));
  p.zmin = std::max(zmin, kNearM);
  return p.x0 <= p.x1 && p.y0 <= p.y1;
}

Prepared Prepare(const Primitive& prim, int index, const Isometry3d& camera_from_world) {
  const Isometry3d local_from_cam = prim.world_from_local.inverse() * camera_from_world.inverse();
  Prepared p;
  p.R = local_from_cam.linear();
  p.o = local_from_cam.translation();
  p.h = prim.half_extents_m;
  p.shape = prim.shape;
  p.glass = prim.material.glass;
  p.zmin = kNearM;
  p.index = index;
  p.x0 = p.y0 = 0;
  p.x1 = p.y1 = -1;
  return p;
}

// Prepared primitives sorted by zmin, and per-tile lists of them.
struct TileGrid {
  std::vector<Prepared> prims;
  std::vector<std::vector<int>> tiles;
  int ntx = 0, nty = 0;
};

TileGrid BuildTiles(const Scene& scene, const PinholeCamera& cam, const Isometry3d& camera_from_world) {
  TileGrid g;
  for (std::size_t i = 0; i < scene.primitives.size(); ++i) {
    Prepared p = Prepare(scene.primitives[i], static_cast<int>(i), camera_from_world);
    if (ScreenRect(p, cam, 0, 0, cam.width - 1, cam.height - 1)) g.prims.push_back(p);
  }
  std::stable_sort(g.prims.begin(), g.prims.end(), [](const Prepared& a, const Prepared& b) {
    return a.zmin < b.zmin || (a.zmin == b.zmin && a.index < b.index);
  });
  g.ntx = (cam.width + kTile - 1) / kTile;
  g.nty = (cam.height + kTile - 1) / kTile;
  g.tiles.assign(static_cast<std::size_t>(g.ntx * g.nty), {});
  for (std::size_t k = 0; k < g.prims.size(); ++k) {
    const Prepared& p = g.prims[k];
    for (int ty = p.y0 / kTile; ty <= p.y1 / kTile; ++ty)
      for (int tx = p.x0 / kTile; tx <= p.x1 / kTile; ++tx) g.tiles[ty * g.ntx + tx].push_back(static_cast<int>(k));
  }
  return g;
}

struct LightInCam {
  Vector3d pos;
  Vector3f rgb;
};

// Linear -> 8-bit sRGB-ish (gamma 2.2) as float, 4096 steps over [0, 1].
const std::array<float, 4097>& GammaLut() {
  static const std::array<float, 4097> lut = [] {
    std::array<float, 4097> t{};
    for (int i = 0; i <= 4096; ++i) t[i] = 255.0f * std::pow(static_cast<float>(i) / 4096.0f, 1.0f / 2.2f);
    return t;
  }();
  return lut;
}
inline float ToDisplay(float linear) {
  const int i = static_cast<int>(std::clamp(linear, 0.0f, 1.0f) * 4096.0f + 0.5f);
  return GammaLut()[i];
}

inline float PowInt(float x, float e) {
  // x^e for x in [0,1]; e >= 1. Cheap: exp2(e*log2(x)).
  return x <= 0.0f ? 0.0f : std::exp2(e * std::log2(x));
}

}  // namespace

void RenderOptions::Validate() const {
  auto nonneg = [](double v) { return std::isfinite(v) && v >= 0.0; };
  if (!nonneg(image_noise_sigma) || image_noise_sigma > 50) Bad("image_noise_sigma", "must be in [0, 50] levels");
  if (!nonneg(blur_sigma_px) || blur_sigma_px > 20) Bad("blur_sigma_px", "must be in [0, 20] px");
  if (!nonneg(depth_noise_per_m) || depth_noise_per_m > 0.1) Bad("depth_noise_per_m", "must be in [0, 0.1] 1/m");
  if (!nonneg(depth_min_m)) Bad("depth_min_m", "must be >= 0");
  if (!(depth_max_m > depth_min_m) || depth_max_m > 65.0) Bad("depth_max_m", "must be > depth_min_m and <= 65 m");
  if (!(specular_dropout >= 0 && specular_dropout <= 1)) Bad("specular_dropout", "must be in [0, 1]");
  if (!nonneg(laser_sigma_m) || laser_sigma_m > 1) Bad("laser_sigma_m", "must be in [0, 1] m");
  if (!nonneg(laser_min_range_m)) Bad("laser_min_range_m", "must be >= 0");
  if (!(laser_max_range_m > laser_min_range_m)) Bad("laser_max_range_m", "must be > laser_min_range_m");
  if (!(laser_fov_rad > 0 && laser_fov_rad <= 2 * M_PI)) Bad("laser_fov_rad", "must be in (0, 2 pi]");
  if (!(laser_step_rad > 1e-5 && laser_step_rad <= laser_fov_rad)) Bad("laser_step_rad", "must be in (1e-5, fov]");
  if (supersample < 1 || supersample > 16) Bad("supersample", "must be in [1, 16] rays per pixel side");
  if (!nonneg(supersample_edge_levels) || supersample_edge_levels > 255) Bad("supersample_edge_levels", "must be in [0, 255] levels");
}

CameraImage RenderCamera(const Scene& scene, const PinholeCamera& cam, const Isometry3d& camera_from_world,
                         const RenderOptions& options, std::uint64_t noise_seed, bool with_depth) {
  options.Validate();
  cam.Validate();
  const int W = cam.width, H = cam.height;
  CameraImage out;
  out.bgr.create(H, W, CV_8UC3);
  out.part_id.create(H, W, CV_32SC1);
  out.true_depth_m.create(H, W, CV_32FC1);
  if (with_depth) out.depth_m.create(H, W, CV_32FC1);
  SynthRng image_rng(noise_seed, 1);
  SynthRng depth_rng(noise_seed, 2);
  const float nan = std::numeric_limits<float>::quiet_NaN();

  if (scene.cameras_covered) {
    const float level = ToDisplay(scene.cover_level);
    for (int v = 0; v < H; ++v) {
      auto* row = out.bgr.ptr<cv::Vec3b>(v);
      for (int u = 0; u < W; ++u) {
        const float n = static_cast<float>(options.image_noise_sigma) * image_rng.FastNormal();
        const auto g = cv::saturate_cast<std::uint8_t>(level + n);
        row[u] = cv::Vec3b(g, g, g);
      }
    }
    out.part_id.setTo(-1);
    out.true_depth_m.setTo(std::numeric_limits<float>::infinity());
    if (with_depth) out.depth_m.setTo(nan);
    return out;
  }

  const TileGrid grid = BuildTiles(scene, cam, camera_from_world);
  std::vector<LightInCam> lights;
  for (const Light& l : scene.lights) lights.push_back({camera_from_world * l.position_world, l.rgb});
  const Vector3d up = camera_from_world.linear() * Vector3d::UnitZ();
  // Per pixel: specular strength (for depth dropout).
  std::vector<float> spec_buf(with_depth ? static_cast<std::size_t>(W) * H : 0, 0.0f);

  auto shade = [&](const Prepared& p, const Vector3d& d_cam, const Vector3d& d_local, double t, float* spec_out) {
    const Primitive& prim = scene.primitives[p.index];
    const Material& m = prim.material;
    const Vector3d p_local = p.o + t * d_local;
    Vector3d n = p.R.transpose() * NormalLocal(p.shape, p.h, p_local);
    const Vector3d x = t * d_cam;
    const Vector3d view = -d_cam.normalized();
    if (n.dot(view) < 0) n = -n;
    const Vector3f albedo = Albedo(m, p_local + prim.texture_offset_m);
    // Hemisphere ambient: faces looking up get more of it than walls, walls more than undersides.
    Vector3f diffuse = scene.ambient_rgb * static_cast<float>(0.72 + 0.28 * n.dot(up));
    float spec = 0.0f;
    Vector3f spec_rgb = Vector3f::Zero();
    for (const LightInCam& l : lights) {
      Vector3d L = l.pos - x;
      const double dist2 = L.squaredNorm();
      L /= std::sqrt(dist2);
      const double ndl = n.dot(L);
      if (ndl <= 0) continue;
      const float atten = static_cast<float>(1.0 / (1.0 + 0.06 * dist2));
      diffuse += l.rgb * static_cast<float>(ndl) * atten;
      const double ndh = n.dot((L + view).normalized());
      if (ndh > 0 && m.specular > 0) {
        const float s = m.specular * PowInt(static_cast<float>(ndh), m.shininess) * atten;
        spec_rgb += l.rgb * s;
        spec += s;
      }
    }
    Vector3f c;
    if (m.metallic) {
      // Reflected environment: bright above (ceiling, a window band), dark below.
      const Vector3d r = d_cam.normalized() - 2.0 * d_cam.normalized().dot(n) * n;
      const float e = static_cast<float>(r.dot(up));
      const float band = std::exp(-((e - 0.35f) * (e - 0.35f)) / 0.01f);
      const float env = 0.12f + 0.5f * std::clamp((e + 0.2f) / 1.0f, 0.0f, 1.0f) + 0.9f * band;
      c = albedo.cwiseProduct(diffuse) * 0.35f + albedo * (env * 0.6f * m.specular) + spec_rgb.cwiseProduct(albedo) * 1.5f +
          spec_rgb * 0.3f;
      spec += 0.5f * band * m.specular;
    } else {
      c = albedo.cwiseProduct(diffuse) + spec_rgb;
    }
    if (spec_out) *spec_out = spec;
    return c;
  };

  // One ray through normalised image point (x, y) of pixel (u, v) (the pixel selects the tile and
  // the primitives' screen rectangles, which have a 1 px margin, so sub-pixel offsets within
  // ±0.5 px stay inside them). Returns the linear colour; *hit = grid index or -1.
  auto trace = [&](int u, int v, double x, double y, int* hit, double* hit_t, float* spec_out) -> Vector3f {
    const Vector3d d_cam(x, y, 1.0);
    const std::vector<int>& list = grid.tiles[static_cast<std::size_t>((v / kTile) * grid.ntx + u / kTile)];
    double best_t = kNoHit;
    int best = -1;
    Vector3d best_d;
    for (int k : list) {
      const Prepared& p = grid.prims[k];
      if (p.zmin >= best_t) break;
      if (u < p.x0 || u > p.x1 || v < p.y0 || v > p.y1) continue;
      const Vector3d d = p.R * d_cam;
      const double t = Intersect(p, d, kNearM);
      if (t < best_t) best_t = t, best = k, best_d = d;
    }
    *hit = best;
    *hit_t = best_t;
    float spec = 0.0f;
    Vector3f colour;
    if (best < 0) {
      colour = scene.background_rgb;
    } else {
      const Prepared& p = grid.prims[best];
      colour = shade(p, d_cam, best_d, best_t, &spec);
      if (p.glass) {
        // Continue behind the pane (glass skipped) and blend.
        double t2 = kNoHit;
        int k2 = -1;
        Vector3d d2;
        for (int k : list) {
          const Prepared& q = grid.prims[k];
          if (q.glass) continue;
          if (q.zmin >= t2) break;
          if (u < q.x0 || u > q.x1 || v < q.y0 || v > q.y1) continue;
          const Vector3d d = q.R * d_cam;
          const double t = Intersect(q, d, best_t);
          if (t < t2) t2 = t, k2 = k, d2 = d;
        }
        const Vector3f behind = k2 >= 0 ? shade(grid.prims[k2], d_cam, d2, t2, nullptr) : scene.background_rgb;
        colour = 0.72f * behind + 0.28f * colour;
        spec = 1.0f;  // no depth on glass anyway
      }
    }
    if (spec_out) *spec_out = spec;
    return colour;
  };

  // Centre rays: ids, true depth, specular strength and the linear colour of every pixel.
  std::vector<Vector3f> linear(static_cast<std::size_t>(W) * H);
  std::vector<int> hit_buf(static_cast<std::size_t>(W) * H);
  for (int v = 0; v < H; ++v) {
    auto* ids = out.part_id.ptr<std::int32_t>(v);
    auto* tz = out.true_depth_m.ptr<float>(v);
    const double y = (v - cam.cy) / cam.fy;
    for (int u = 0; u < W; ++u) {
      const double x = (u - cam.cx) / cam.fx;
      int best = -1;
      double best_t = kNoHit;
      float spec = 0.0f;
      const std::size_t i = static_cast<std::size_t>(v) * W + u;
      linear[i] = trace(u, v, x, y, &best, &best_t, &spec);
      hit_buf[i] = best;
      if (best < 0) {
        ids[u] = -1;
        tz[u] = std::numeric_limits<float>::infinity();
      } else {
        ids[u] = scene.primitives[grid.prims[best].index].part;
        tz[u] = static_cast<float>(best_t);
      }
      if (with_depth) spec_buf[i] = (best >= 0 && grid.prims[best].glass) ? -1.0f : spec;
    }
  }
  // Pixel-area integration (RenderOptions::supersample): N×N sub-pixel rays, linear mean.
  if (options.supersample > 1) {
    const int n = options.supersample;
    const auto edge = static_cast<float>(options.supersample_edge_levels);
    auto differs = [&](std::size_t a, std::size_t b) {
      if (hit_buf[a] != hit_buf[b]) return true;
      for (int c = 0; c < 3; ++c)
        if (std::abs(ToDisplay(linear[a][c]) - ToDisplay(linear[b][c])) > edge) return true;
      return false;
    };
    std::vector<Vector3f> integrated(linear);
    for (int v = 0; v < H; ++v) {
      for (int u = 0; u < W; ++u) {
        const std::size_t i = static_cast<std::size_t>(v) * W + u;
        const bool need = edge <= 0.0f || (u > 0 && differs(i, i - 1)) || (u + 1 < W && differs(i, i + 1)) ||
                          (v > 0 && differs(i, i - W)) || (v + 1 < H && differs(i, i + W));
        if (!need) continue;
        Vector3f sum = Vector3f::Zero();
        for (int sy = 0; sy < n; ++sy) {
          const double y = (v + (sy + 0.5) / n - 0.5 - cam.cy) / cam.fy;
          for (int sx = 0; sx < n; ++sx) {
            const double x = (u + (sx + 0.5) / n - 0.5 - cam.cx) / cam.fx;
            int hit = -1;
            double t = kNoHit;
            sum += trace(u, v, x, y, &hit, &t, nullptr);
          }
        }
        integrated[i] = sum / static_cast<float>(n * n);
      }
    }
    linear.swap(integrated);
  }
  for (int v = 0; v < H; ++v) {
    auto* row = out.bgr.ptr<cv::Vec3b>(v);
    for (int u = 0; u < W; ++u) {
      const Vector3f& colour = linear[static_cast<std::size_t>(v) * W + u];
      row[u] = cv::Vec3b(static_cast<std::uint8_t>(ToDisplay(colour[2]) + 0.5f),
                         static_cast<std::uint8_t>(ToDisplay(colour[1]) + 0.5f),
                         static_cast<std::uint8_t>(ToDisplay(colour[0]) + 0.5f));
    }
  }
  if (options.blur_sigma_px > 0) cv::GaussianBlur(out.bgr, out.bgr, cv::Size(0, 0), options.blur_sigma_px);
  if (options.image_noise_sigma > 0) {
    const float sigma = static_cast<float>(options.image_noise_sigma);
    for (int v = 0; v < H; ++v) {
      auto* row = out.bgr.ptr<std::uint8_t>(v);
      for (int i = 0; i < 3 * W; ++i) row[i] = cv::saturate_cast<std::uint8_t>(row[i] + sigma * image_rng.FastNormal());
    }
  }
  if (with_depth) {
    const auto coeff = static_cast<float>(options.depth_noise_per_m);
    const auto zmin = static_cast<float>(options.depth_min_m), zmax = static_cast<float>(options.depth_max_m);
    for (int v = 0; v < H; ++v) {
      const auto* tz = out.true_depth_m.ptr<float>(v);
      auto* dz = out.depth_m.ptr<float>(v);
      const auto* ids = out.part_id.ptr<std::int32_t>(v);
      for (int u = 0; u < W; ++u) {
        const float z = tz[u];
        const float spec = spec_buf[static_cast<std::size_t>(v) * W + u];
        if (ids[u] < 0 || spec < 0.0f || !(z >= zmin && z <= zmax)) {
          dz[u] = nan;
          continue;
        }
        if (spec > 0.35f && options.specular_dropout > 0 && depth_rng.Bernoulli(options.specular_dropout)) {
          dz[u] = nan;
          continue;
        }
        dz[u] = z + coeff * z * z * depth_rng.FastNormal();
      }
    }
  }
  return out;
}

LaserScan RenderLaserScan(const Scene& scene, const Isometry3d& world_from_laser, const RenderOptions& options,
                          std::uint64_t noise_seed) {
  options.Validate();
  LaserScan scan;
  const int n = static_cast<int>(std::floor(options.laser_fov_rad / options.laser_step_rad + 1e-9)) + 1;
  scan.angle_min_rad = -0.5 * (n - 1) * options.laser_step_rad;
  scan.angle_increment_rad = options.laser_step_rad;
  scan.range_min_m = options.laser_min_range_m;
  scan.range_max_m = options.laser_max_range_m;
  scan.ranges_m.assign(static_cast<std::size_t>(n), std::numeric_limits<double>::quiet_NaN());
  std::vector<Isometry3d> local_from_laser;
  local_from_laser.reserve(scene.primitives.size());
  for (const Primitive& p : scene.primitives) local_from_laser.push_back(p.world_from_local.inverse() * world_from_laser);
  SynthRng rng(noise_seed, 3);
  for (int i = 0; i < n; ++i) {
    const double a = scan.AngleRad(static_cast<std::size_t>(i));
    const Vector3d d(std::cos(a), std::sin(a), 0.0);
    double best = kNoHit;
    for (std::size_t k = 0; k < scene.primitives.size(); ++k) {
      const Primitive& p = scene.primitives[k];
      const double t = IntersectLocal(p.shape, p.half_extents_m, local_from_laser[k].translation(),
                                      local_from_laser[k].linear() * d, 0.0);
      best = std::min(best, t);
    }
    const double noise = rng.Normal(0.0, 1.0);  // drawn for every beam: stable stream
    if (best <= options.laser_max_range_m) {
      const double r = best + options.laser_sigma_m * noise;
      if (r >= options.laser_min_range_m && r <= options.laser_max_range_m) scan.ranges_m[i] = r;
    }
  }
  return scan;
}

PartCoverage MeasurePartCoverage(const Scene& scene, const PinholeCamera& cam, const Isometry3d& camera_from_world,
                                 const cv::Mat& part_id, int part, int stride) {
  if (part < 0 || part >= static_cast<int>(scene.parts.size()))
    throw std::invalid_argument("MeasurePartCoverage: part " + std::to_string(part) + " out of range");
  if (stride < 1) throw std::invalid_argument("MeasurePartCoverage: stride must be >= 1");
  if (part_id.type() != CV_32SC1 || part_id.cols != cam.width || part_id.rows != cam.height)
    throw std::invalid_argument("MeasurePartCoverage: part_id must be CV_32SC1 of the camera's size");
  // Parts counted: the part, plus the handles mounted on it when it is a front.
  std::vector<char> member(scene.parts.size(), 0);
  member[part] = 1;
  const PartKind kind = scene.parts[part].kind;
  const bool is_front = kind == PartKind::kDoorLeaf || kind == PartKind::kCabinetDoor || kind == PartKind::kDrawerFront;
  if (is_front)
    for (std::size_t q = 0; q < scene.parts.size(); ++q)
      if (scene.parts[q].kind == PartKind::kHandle && scene.parts[q].front == scene.parts[part].front) member[q] = 1;

  PartCoverage cov;
  int u_min = cam.width, v_min = cam.height, u_max = -1, v_max = -1;
  long visible_grid = 0;
  for (int v = 0; v < cam.height; ++v) {
    const auto* ids = part_id.ptr<std::int32_t>(v);
    for (int u = 0; u < cam.width; ++u) {
      const int id = ids[u];
      if (id < 0 || !member[id]) continue;
      ++cov.visible_px;
      u_min = std::min(u_min, u), u_max = std::max(u_max, u), v_min = std::min(v_min, v), v_max = std::max(v_max, v);
      if (u % stride == 0 && v % stride == 0) ++visible_grid;
    }
  }
  if (cov.visible_px > 0) cov.box = Box2d{u_min - 0.5, v_min - 0.5, double(u_max - u_min + 1), double(v_max - v_min + 1)};
  if (scene.cameras_covered) return cov;

  // Unoccluded area: cast the members alone over their projected rectangle (up to 2 image sizes
  // beyond the border, so truncation counts as not visible).
  std::vector<Prepared> prims;
  int rx0 = std::numeric_limits<int>::max(), ry0 = rx0, rx1 = std::numeric_limits<int>::min(), ry1 = rx1;
  for (std::size_t i = 0; i < scene.primitives.size(); ++i) {
    if (!member[scene.primitives[i].part]) continue;
    Prepared p = Prepare(scene.primitives[i], static_cast<int>(i), camera_from_world);
    if (!ScreenRect(p, cam, -2 * cam.width, -2 * cam.height, 3 * cam.width - 1, 3 * cam.height - 1)) continue;
    rx0 = std::min(rx0, p.x0), ry0 = std::min(ry0, p.y0), rx1 = std::max(rx1, p.x1), ry1 = std::max(ry1, p.y1);
    prims.push_back(p);
  }
  if (prims.empty()) return cov;
  auto first_on_grid = [stride](int a) { return a >= 0 ? ((a + stride - 1) / stride) * stride : -((-a) / stride) * stride; };
  long full = 0;
  for (int v = first_on_grid(ry0); v <= ry1; v += stride) {
    const double y = (v - cam.cy) / cam.fy;
    for (int u = first_on_grid(rx0); u <= rx1; u += stride) {
      const Vector3d d_cam((u - cam.cx) / cam.fx, y, 1.0);
      for (const Prepared& p : prims) {
        if (u < p.x0 || u > p.x1 || v < p.y0 || v > p.y1) continue;
        if (Intersect(p, p.R * d_cam, kNearM) < kNoHit) {
          ++full;
          if (u < 0 || v < 0 || u >= cam.width || v >= cam.height) cov.truncated = true;
          break;
        }
      }
    }
  }
  const long vis = stride == 1 ? cov.visible_px : visible_grid;
  cov.visible = full > 0 ? std::min(1.0, static_cast<double>(vis) / static_cast<double>(full)) : 0.0;
  return cov;
}

}  // namespace ajar::synth
