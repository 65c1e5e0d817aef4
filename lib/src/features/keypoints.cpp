#include "ajar/features/keypoints.hpp"

#include "ajar/core/json_file.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <tuple>
#include <Eigen/QR>

namespace ajar::features {

double CutBarMidpointSigma(double bar_max_length_m, double visible_m) {
  return std::max(0.0, bar_max_length_m - visible_m) / (2.0 * std::sqrt(3.0));
}

std::string HandleKindName(HandleKind kind) {
  switch (kind) {
    case HandleKind::kLever: return "lever";
    case HandleKind::kKnob: return "knob";
    case HandleKind::kBar: return "bar";
  }
  return "lever";
}

HandleKind ParseHandleKind(const std::string& name) {
  if (name == "lever") return HandleKind::kLever;
  if (name == "knob") return HandleKind::kKnob;
  if (name == "bar") return HandleKind::kBar;
  throw std::invalid_argument("unknown handle kind '" + name + "' (expected lever, knob or bar)");
}

std::string TurnDirection(TurnSide side) { return side == TurnSide::kAxisLeft ? "clockwise" : "anticlockwise"; }

KeypointParams KeypointModel::For(HandleKind kind) const {
  auto it = params.find(kind);
  return it == params.end() ? KeypointParams{} : it->second;
}

namespace {
struct Acc {
  double s = 0, s2 = 0;
  int n = 0;
  void Add(double x) { s += x, s2 += x * x, ++n; }
  double Mean() const { return n ? s / n : 0.0; }
  double Std() const { return n > 1 ? std::sqrt(std::max(0.0, (s2 - s * s / n) / (n - 1))) : 0.0; }
};
}  // namespace

KeypointView ViewOf(const Eigen::Vector3d& ray, const Eigen::Matrix3d& R) {
  const Eigen::Vector3d r = ray.normalized();
  const double d = std::max(1e-6, -r.dot(R.col(2)));
  return {r.dot(R.col(0)) / d, r.dot(R.col(1)) / d};
}

namespace {
// Views are clamped to ±56° (tan 1.5): the linear model is fitted on and trusted for that range.
Eigen::Vector4d ViewFeatures(const KeypointView& v, bool mirror) {
  const double s = std::clamp(mirror ? -v.s : v.s, -1.5, 1.5);
  const double t = std::clamp(v.t, -1.5, 1.5);
  return {1.0, s, t, std::abs(s)};
}
// Least squares y ≈ X c; returns c and the rms residual.
std::pair<std::vector<double>, double> FitLinear(const std::vector<Eigen::Vector4d>& X, const std::vector<double>& y) {
  Eigen::MatrixXd A(static_cast<Eigen::Index>(X.size()), 4);
  Eigen::VectorXd b(static_cast<Eigen::Index>(X.size()));
  for (std::size_t i = 0; i < X.size(); ++i) A.row(static_cast<Eigen::Index>(i)) = X[i].transpose(), b[static_cast<Eigen::Index>(i)] = y[i];
  const Eigen::Vector4d c = A.colPivHouseholderQr().solve(b);
  const double rms = std::sqrt((A * c - b).squaredNorm() / static_cast<double>(std::max<std::size_t>(1, X.size() - 4)));
  return {{c[0], c[1], c[2], c[3]}, rms};
}
double EvalLinear(const std::vector<double>& c, const Eigen::Vector4d& f) {
  return c[0] * f[0] + c[1] * f[1] + c[2] * f[2] + c[3] * f[3];
}
}  // namespace

bool UsableKeypointSample(const KeypointSample& s, std::string* why) {
  auto no = [&](const std::string& w) {
    if (why) *why = w;
    return false;
  };
  const Box2d& b = s.box;
  if (!(std::isfinite(b.x) && std::isfinite(b.y) && std::isfinite(b.w) && std::isfinite(b.h)))
    return no("box is not finite");
  if (!(b.w >= 1.0 && b.h >= 1.0)) return no("box is smaller than 1 x 1 px");
  auto inside = [&](const Eigen::Vector2d& p) {
    const double rx = (p.x() - b.x) / b.w, ry = (p.y() - b.y) / b.h;
    return p.allFinite() && rx >= -kKeypointRelMargin && rx <= 1 + kKeypointRelMargin && ry >= -kKeypointRelMargin &&
           ry <= 1 + kKeypointRelMargin;
  };
  if (!inside(s.p1_img)) return no("p1_img lies more than half a box outside the box");
  // Only p2's x is fitted (γ; its y is β's), so only its x is checked.
  if (s.p2_img) {
    const double rx = (s.p2_img->x() - b.x) / b.w;
    if (!(std::isfinite(rx) && rx >= -kKeypointRelMargin && rx <= 1 + kKeypointRelMargin))
      return no("p2_img lies more than half a box outside the box");
  }
  return true;
}

KeypointModel FitKeypointModel(const std::vector<KeypointSample>& samples) {
  KeypointModel model;
  for (HandleKind kind : {HandleKind::kLever, HandleKind::kKnob, HandleKind::kBar}) {
    Acc a, b, g, off;
    std::vector<Eigen::Vector4d> Xa, Xg;
    std::vector<double> ya, yb, yg;
    for (const auto& s : samples) {
      if (s.kind != kind || !UsableKeypointSample(s)) continue;
      const bool mirror = kind == HandleKind::kLever && s.side == TurnSide::kAxisRight;
      auto rel_x = [&](double u) {
        const double r = (u - s.box.x) / s.box.w;
        return mirror ? 1.0 - r : r;
      };
      a.Add(rel_x(s.p1_img.x()));
      b.Add((s.p1_img.y() - s.box.y) / s.box.h);
      if (s.p2_img) g.Add(rel_x(s.p2_img->x()));
      if (s.offset_m) off.Add(*s.offset_m);
      if (s.view) {
        const Eigen::Vector4d f = ViewFeatures(*s.view, mirror);
        Xa.push_back(f);
        ya.push_back(rel_x(s.p1_img.x()));
        yb.push_back((s.p1_img.y() - s.box.y) / s.box.h);
        if (s.p2_img) Xg.push_back(f), yg.push_back(rel_x(s.p2_img->x()));
      }
    }
    if (a.n == 0) continue;
    KeypointParams p;
    p.alpha = a.Mean();
    p.beta = b.Mean();
    p.sigma_alpha = a.Std();
    p.sigma_beta = b.Std();
    if (g.n > 0) {
      p.gamma = g.Mean();
      p.sigma_gamma = g.Std();
    } else {
      p.gamma = p.alpha;
      p.sigma_gamma = p.sigma_alpha;
    }
    if (off.n > 0) {
      p.offset_m = off.Mean();
      p.sigma_offset_m = off.Std();
    }
    p.samples = a.n;
    if (Xa.size() >= 8) {
      std::tie(p.alpha_view, p.sigma_alpha_view) = FitLinear(Xa, ya);
      std::tie(p.beta_view, p.sigma_beta_view) = FitLinear(Xa, yb);
      if (Xg.size() >= 8) std::tie(p.gamma_view, p.sigma_gamma_view) = FitLinear(Xg, yg);
      else p.gamma_view = p.alpha_view, p.sigma_gamma_view = p.sigma_alpha_view;
    }
    model.params[kind] = p;
  }
  return model;
}

void SaveKeypointModel(const KeypointModel& model, const std::filesystem::path& path) {
  nlohmann::ordered_json j;
  j["schema"] = "ajar/keypoints/1";
  j["canonical_side"] = "axis at the left end of the box (lever pointing right); mirrored: 1-alpha, 1-gamma";
  j["fitted_from"] = model.fitted_from;
  nlohmann::ordered_json kinds = nlohmann::ordered_json::object();
  for (const auto& [kind, p] : model.params) {
    kinds[HandleKindName(kind)] = {{"alpha", p.alpha},           {"beta", p.beta},
                                   {"gamma", p.gamma},           {"sigma_alpha", p.sigma_alpha},
                                   {"sigma_beta", p.sigma_beta}, {"sigma_gamma", p.sigma_gamma},
                                   {"offset_m", p.offset_m},     {"sigma_offset_m", p.sigma_offset_m},
                                   {"samples", p.samples}};
    if (!p.alpha_view.empty()) {
      kinds[HandleKindName(kind)]["view_model"] = {
          {"features", "1, s, t, |s|"},          {"alpha", p.alpha_view},
          {"beta", p.beta_view},                 {"gamma", p.gamma_view},
          {"sigma_alpha", p.sigma_alpha_view},   {"sigma_beta", p.sigma_beta_view},
          {"sigma_gamma", p.sigma_gamma_view}};
    }
  }
  j["kinds"] = kinds;
  WriteJsonFile(j, path, 2);
}

KeypointModel LoadKeypointModel(const std::filesystem::path& path) {
  const nlohmann::json j = ReadJsonFile(path);
  if (!j.is_object() || !j.contains("schema") || j["schema"] != "ajar/keypoints/1")
    throw std::runtime_error(path.string() + ": field 'schema': expected \"ajar/keypoints/1\"");
  if (!j.contains("kinds") || !j["kinds"].is_object()) throw std::runtime_error(path.string() + ": field 'kinds' missing");
  KeypointModel m;
  if (j.contains("fitted_from")) {
    if (!j["fitted_from"].is_string()) throw std::runtime_error(path.string() + ": field 'fitted_from': not a string");
    m.fitted_from = j["fitted_from"].get<std::string>();
  }
  for (const auto& [name, v] : j["kinds"].items()) {
    try {
      KeypointParams p;
      p.alpha = v.at("alpha").get<double>();
      p.beta = v.at("beta").get<double>();
      p.gamma = v.at("gamma").get<double>();
      p.sigma_alpha = v.value("sigma_alpha", p.sigma_alpha);
      p.sigma_beta = v.value("sigma_beta", p.sigma_beta);
      p.sigma_gamma = v.value("sigma_gamma", p.sigma_gamma);
      p.offset_m = v.value("offset_m", p.offset_m);
      p.sigma_offset_m = v.value("sigma_offset_m", p.sigma_offset_m);
      p.samples = v.contains("samples") ? JsonInt(v["samples"], "samples", 0, std::numeric_limits<int>::max()) : 0;
      if (v.contains("view_model")) {
        const auto& w = v["view_model"];
        p.alpha_view = w.at("alpha").get<std::vector<double>>();
        p.beta_view = w.at("beta").get<std::vector<double>>();
        p.gamma_view = w.at("gamma").get<std::vector<double>>();
        if (p.alpha_view.size() != 4 || p.beta_view.size() != 4 || p.gamma_view.size() != 4)
          throw std::runtime_error("view_model coefficients need 4 values each");
        for (const auto* c : {&p.alpha_view, &p.beta_view, &p.gamma_view})
          for (double x : *c)
            if (!(std::abs(x) <= 100)) throw std::runtime_error("a view_model coefficient is above 100 in magnitude or not finite");
        p.sigma_alpha_view = w.value("sigma_alpha", p.sigma_alpha_view);
        p.sigma_beta_view = w.value("sigma_beta", p.sigma_beta_view);
        p.sigma_gamma_view = w.value("sigma_gamma", p.sigma_gamma_view);
      }
      for (const auto& [what, v] : {std::pair<const char*, double>{"alpha", p.alpha}, {"beta", p.beta}, {"gamma", p.gamma}})
        if (!(v >= -kKeypointRelMargin && v <= 1 + kKeypointRelMargin))
          throw std::runtime_error(std::string(what) + " = " + std::to_string(v) + " is outside [-0.5, 1.5] (box-relative)");
      for (double v : {p.sigma_alpha, p.sigma_beta, p.sigma_gamma, p.sigma_offset_m})
        if (!(v >= 0 && v <= 10)) throw std::runtime_error("a sigma is negative, above 10 or not finite");
      if (!(std::abs(p.offset_m) <= 1.0)) throw std::runtime_error("offset_m is above 1 m in magnitude or not finite");
      m.params[ParseHandleKind(name)] = p;
    } catch (const std::exception& e) {
      throw std::runtime_error(path.string() + ": field 'kinds." + name + "': " + e.what());
    }
  }
  return m;
}

Keypoints ComputeKeypoints(const Box2d& box, HandleKind kind, TurnSide side, const KeypointModel& model,
                           double box_sigma_px, const std::optional<KeypointView>& view) {
  const KeypointParams p = model.For(kind);
  const bool mirror = kind == HandleKind::kLever && side == TurnSide::kAxisRight;
  double alpha = p.alpha, beta = p.beta, gamma = p.gamma;
  double sa = p.sigma_alpha, sb = p.sigma_beta, sg = p.sigma_gamma;
  if (view && p.alpha_view.size() == 4 && p.beta_view.size() == 4 && p.gamma_view.size() == 4) {
    const Eigen::Vector4d f = ViewFeatures(*view, mirror);
    alpha = std::clamp(EvalLinear(p.alpha_view, f), -0.25, 1.25);
    beta = std::clamp(EvalLinear(p.beta_view, f), -0.25, 1.25);
    gamma = std::clamp(EvalLinear(p.gamma_view, f), -0.25, 1.25);
    sa = p.sigma_alpha_view, sb = p.sigma_beta_view, sg = p.sigma_gamma_view;
  }
  const double a = mirror ? 1.0 - alpha : alpha;
  const double g = mirror ? 1.0 - gamma : gamma;
  Keypoints k;
  k.p1_img = {box.x + a * box.w, box.y + beta * box.h};
  const double b2 = box_sigma_px * box_sigma_px;
  k.p1_cov_px2 = Eigen::Vector2d(std::pow(sa * box.w, 2) + b2, std::pow(sb * box.h, 2) + b2).asDiagonal();
  if (kind == HandleKind::kLever) {
    k.p2_img = Eigen::Vector2d(box.x + g * box.w, box.y + beta * box.h);
    k.p2_cov_px2 = Eigen::Vector2d(std::pow(sg * box.w, 2) + b2, std::pow(sb * box.h, 2) + b2).asDiagonal();
  }
  return k;
}

TurnSide TurnSideFromDoorBox(const Box2d& handle_box, const Box2d& door_box) {
  return handle_box.Centre().x() > door_box.Centre().x() ? TurnSide::kAxisRight : TurnSide::kAxisLeft;
}

TurnSide TurnSideFromHinge(const std::string& hinge_side) {
  if (hinge_side == "left") return TurnSide::kAxisRight;
  if (hinge_side == "right") return TurnSide::kAxisLeft;
  throw std::invalid_argument("hinge side must be 'left' or 'right', got '" + hinge_side + "'");
}

HandleKind InferHandleKind(const Box2d& box, const std::string& front_class) {
  const double aspect = box.h > 0 ? box.w / box.h : 1.0;
  if (aspect < 0.6) return HandleKind::kBar;   // vertical bar pull
  if (aspect < 1.45) return HandleKind::kKnob;
  return front_class == "door" ? HandleKind::kLever : HandleKind::kBar;
}

HandleKind InferHandleKindMetric(double width_m, double height_m, const std::string& front_class,
                                 double lever_min_width_m, double lever_min_aspect) {
  if (height_m > 1.5 * width_m) return HandleKind::kBar;
  if (width_m > lever_min_width_m && width_m > lever_min_aspect * height_m)
    return front_class == "door" ? HandleKind::kLever : HandleKind::kBar;
  return HandleKind::kKnob;
}

double KnobWidthLine::At(double s) const { return width_m + width_per_tan_m * std::min(std::abs(s), max_tan); }

HandleKind InferHandleKindKnobLine(double width_m, double height_m, double view_tan, const std::string& front_class,
                                   const KnobWidthLine& line) {
  if (height_m > 1.5 * width_m) return HandleKind::kBar;
  if (width_m > line.At(view_tan) + line.margin_m) return front_class == "door" ? HandleKind::kLever : HandleKind::kBar;
  return HandleKind::kKnob;
}

std::optional<Detection> EnclosingFront(const Box2d& hb, const std::vector<Detection>& fronts, double min_area_ratio) {
  std::optional<Detection> best;
  double best_frac = 0.5;
  for (const auto& f : fronts) {
    if (f.box.Area() < min_area_ratio * hb.Area()) continue;  // the handle itself, boxed as a front
    const double ix = std::max(0.0, std::min(hb.x + hb.w, f.box.x + f.box.w) - std::max(hb.x, f.box.x));
    const double iy = std::max(0.0, std::min(hb.y + hb.h, f.box.y + f.box.h) - std::max(hb.y, f.box.y));
    const double frac = hb.Area() > 0 ? ix * iy / hb.Area() : 0.0;
    // Among fronts covering the handle, prefer the smallest (a cabinet door inside a wall-sized box).
    if (frac >= best_frac && (!best || frac > best_frac + 1e-9 || f.box.Area() < best->box.Area())) {
      best_frac = frac;
      best = f;
    }
  }
  return best;
}

}  // namespace ajar::features
