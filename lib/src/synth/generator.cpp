#include "ajar/synth/generator.hpp"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <stdexcept>

#include "ajar/core/image_io.hpp"
#include "ajar/io/image_files.hpp"
#include "ajar/pcd/pcd_io.hpp"
#include "ajar/synth/random.hpp"

namespace ajar::synth {

namespace {

using Eigen::Isometry3d;
using Eigen::Matrix3d;
using Eigen::Vector3d;
using Json = nlohmann::ordered_json;

constexpr std::uint64_t kRigStream = 0x524947ULL;     // "RIG"
constexpr std::uint64_t kNoiseStream = 0x4e4f495345ULL;  // "NOISE"

[[noreturn]] void Bad(const std::string& field, const std::string& why) {
  throw std::invalid_argument("synth option " + field + ": " + why);
}

Json Vec3(const Vector3d& v) { return Json::array({v.x(), v.y(), v.z()}); }

std::string Stem(int index) {
  char buf[16];
  std::snprintf(buf, sizeof(buf), "%06d", index);
  return buf;
}

std::optional<Eigen::Vector2d> ProjectIfInFront(const PinholeCamera& cam, const Vector3d& p) { return cam.Project(p); }

// Orthonormal frame from z (normal) and an "up" hint: y = up projected ⊥ z, x = y × z.
Matrix3d FrameZUp(const Vector3d& z_axis, const Vector3d& up_hint) {
  const Vector3d z = z_axis.normalized();
  Vector3d y = up_hint - up_hint.dot(z) * z;
  y.normalize();
  const Vector3d x = y.cross(z);
  Matrix3d R;
  R.col(0) = x;
  R.col(1) = y;
  R.col(2) = z;
  return R;
}

PoseWithCovariance MakePose(const Matrix3d& R, const Vector3d& t) {
  Isometry3d T = Isometry3d::Identity();
  T.linear() = R;
  T.translation() = t;
  return PoseWithCovariance::FromIsometry(T, "camera");
}

const char* FrontClass(PartKind kind) { return kind == PartKind::kDoorLeaf ? "door" : "cabinet_door"; }
const char* FrontPartName(PartKind kind) {
  switch (kind) {
    case PartKind::kDoorLeaf: return "door_leaf";
    case PartKind::kCabinetDoor: return "cabinet_door";
    case PartKind::kDrawerFront: return "drawer_front";
    default: return "?";
  }
}

Json PlaneJson(const Eigen::Vector4d& p) { return Json::array({p[0], p[1], p[2], p[3]}); }

// Plane of the handle-side face in camera coordinates, unit normal toward the camera (d > 0).
Eigen::Vector4d FacePlaneInCamera(const FrontTruth& f, const Isometry3d& T) {
  Vector3d n = T.linear() * f.outward_normal_world;
  const Vector3d p0 = T * f.face_corners_world[0];
  double d = -n.dot(p0);
  if (d < 0) n = -n, d = -d;
  return Eigen::Vector4d(n.x(), n.y(), n.z(), d);
}

}  // namespace

SensorSet ParseSensors(const std::string& list) {
  SensorSet s;
  std::stringstream ss(list);
  std::string item;
  int count = 0;
  while (std::getline(ss, item, ',')) {
    const auto b = item.find_first_not_of(" \t"), e = item.find_last_not_of(" \t");
    item = b == std::string::npos ? "" : item.substr(b, e - b + 1);
    if (item == "mono") {
    } else if (item == "stereo") {
      s.stereo = true;
    } else if (item == "depth") {
      s.depth = true;
    } else if (item == "laser") {
      s.laser = true;
    } else if (item == "cloud") {
      s.cloud = s.depth = true;
    } else if (item.empty()) {
      throw std::invalid_argument("--sensors: empty entry in '" + list + "' (expected e.g. mono,stereo,depth,laser)");
    } else {
      throw std::invalid_argument("--sensors: unknown sensor '" + item +
                                  "' (expected a comma list of mono, stereo, depth, laser, cloud)");
    }
    ++count;
  }
  if (count == 0) throw std::invalid_argument("--sensors: empty list (expected e.g. mono,stereo,depth,laser)");
  return s;
}

void RigOptions::Validate() const {
  if (width_px < 16 || width_px > 8192) Bad("width_px", "must be in [16, 8192], got " + std::to_string(width_px));
  if (height_px < 16 || height_px > 8192) Bad("height_px", "must be in [16, 8192], got " + std::to_string(height_px));
  if (!(std::isfinite(focal_px) && focal_px > 1.0)) Bad("focal_px", "must be > 1 px");
  if (!(std::isfinite(baseline_m) && baseline_m > 0.0 && baseline_m <= 2.0))
    Bad("baseline_m", "must be in (0, 2] m, got " + std::to_string(baseline_m));
  if (camera_height_m && !(*camera_height_m >= 0.3 && *camera_height_m <= 2.4))
    Bad("camera_height_m", "must be in [0.3, 2.4] m");
  if (pitch_down_rad && !(*pitch_down_rad >= -0.5 && *pitch_down_rad <= 0.8)) Bad("pitch_down_rad", "must be in [-0.5, 0.8] rad");
  if (!(std::isfinite(laser_height_m) && laser_height_m > 0.02)) Bad("laser_height_m", "must be > 0.02 m");
  if (camera_height_m && laser_height_m >= *camera_height_m) Bad("laser_height_m", "must be below the camera height");
  if (laser_height_m >= 1.0 && !camera_height_m) Bad("laser_height_m", "must be below 1.0 m (the lowest sampled camera height)");
  if (!std::isfinite(laser_forward_m) || std::abs(laser_forward_m) > 1.0) Bad("laser_forward_m", "must be in [-1, 1] m");
}

void SynthOptions::Validate() const {
  if (frames < 1) Bad("frames", "must be >= 1, got " + std::to_string(frames));
  if (png_compression < 0 || png_compression > 9) Bad("png_compression", "must be in [0, 9]");
  rig.Validate();
  scene.Validate();
  sequence.Validate();
  render.Validate();
}

SynthRig MakeSynthRig(const SynthOptions& options) {
  options.Validate();
  const RigOptions& o = options.rig;
  SynthRng rng(options.seed, kRigStream);
  const double h_sampled = rng.Uniform(1.0, 1.6);
  const bool level = rng.Bernoulli(0.5);
  const double pitch_sampled = rng.Uniform(0.0, 0.2);
  const double h = o.camera_height_m.value_or(h_sampled);
  const double pitch = o.pitch_down_rad.value_or(level ? 0.0 : pitch_sampled);

  SynthRig r;
  PinholeCamera cam;
  cam.width = o.width_px;
  cam.height = o.height_px;
  cam.fx = cam.fy = o.focal_px;
  cam.cx = 0.5 * (o.width_px - 1);
  cam.cy = 0.5 * (o.height_px - 1);
  cam.name = "camera";
  r.rig.left = cam;
  const double c = std::cos(pitch), s = std::sin(pitch);
  Matrix3d R;  // columns: camera x, y, z in base coordinates (pitched down by `pitch`)
  R.col(0) = Vector3d(0, -1, 0);
  R.col(1) = Vector3d(-s, 0, -c);
  R.col(2) = Vector3d(c, 0, -s);
  r.base_from_camera = Isometry3d::Identity();
  r.base_from_camera.linear() = R;
  r.base_from_camera.translation() = Vector3d(0, 0, h);
  r.base_from_laser = Isometry3d::Identity();
  r.base_from_laser.translation() = Vector3d(o.laser_forward_m, 0, o.laser_height_m);
  if (options.sensors.stereo) {
    PinholeCamera right = cam;
    right.name = "right";
    r.rig.right = right;
    Isometry3d right_from_left = Isometry3d::Identity();
    right_from_left.translation() = Vector3d(-o.baseline_m, 0, 0);
    r.rig.right_from_left = right_from_left;
  }
  if (options.sensors.laser) r.rig.laser_from_camera = r.base_from_laser.inverse() * r.base_from_camera;
  r.rig.camera_height_m = h;
  r.rig.gravity_in_camera = r.base_from_camera.linear().transpose() * Vector3d(0, 0, -1);
  return r;
}

FrameResult MakeTruth(const SynthOptions& options, const SynthRig& rig, const SynthFrame& frame) {
  const Scene& scene = frame.scene;
  const Isometry3d& T = frame.camera_from_world;
  const Matrix3d& R = T.linear();
  const PinholeCamera& cam = rig.rig.left;
  const Vector3d up_cam = R * Vector3d::UnitZ();
  FrameResult fr;
  fr.image = "frames/" + frame.stem + ".png";
  fr.frame = frame.index;
  fr.width = cam.width;
  fr.height = cam.height;
  fr.camera_from_world = T;

  // Handles (target first), then fronts (target first); include the target ones always, the
  // others when at least one pixel is visible.
  std::vector<ObjectResult> handle_objs, front_objs;
  std::vector<int> handle_front;           // front index (Scene::fronts) per handle object
  std::vector<int> front_obj_index(scene.fronts.size(), -1);
  for (std::size_t fi = 0; fi < scene.fronts.size(); ++fi) {
    const FrontTruth& f = scene.fronts[fi];
    const int stride = f.kind == PartKind::kDoorLeaf ? 8 : 4;
    const PartCoverage cov = MeasurePartCoverage(scene, cam, T, frame.left.part_id, f.part, stride);
    if (fi != 0 && cov.visible_px == 0) continue;
    ObjectResult o;
    o.class_name = FrontClass(f.kind);
    if (cov.box) o.box = *cov.box; else o.extra["box"] = nullptr;
    o.visible = cov.visible;
    Json& x = o.extra;
    x["part"] = FrontPartName(f.kind);
    x["target"] = fi == 0;
    x["visible_px"] = cov.visible_px;
    x["truncated"] = cov.truncated;
    x["plane"] = PlaneJson(FacePlaneInCamera(f, T));
    x["outward_normal"] = Vec3(R * f.outward_normal_world);
    Json corners = Json::array();
    for (const Vector3d& c : f.face_corners_world) corners.push_back(Vec3(T * c));
    x["face_corners"] = corners;
    if (f.hinged) {
      Vector3d hp = f.hinge_point_world;  // at the height of the front's handle (as the door block)
      for (const HandleTruth& h : scene.handles)
        if (h.front == static_cast<int>(fi)) {
          hp.z() = h.p1_world.z();
          break;
        }
      x["hinge_point"] = Vec3(T * hp);
      x["hinge_direction"] = Vec3(up_cam);
      x["angle_rad"] = f.angle_rad;
      x["hinge_side"] = f.hinge_side;
      x["swing"] = f.opens_toward_camera ? "pull" : "push";
    } else {
      x["hinge_point"] = nullptr;
      x["hinge_direction"] = nullptr;
      x["angle_rad"] = nullptr;
      x["opening_m"] = f.opening_m;
    }
    x["width_m"] = f.width_m;
    x["height_m"] = f.height_m;
    x["thickness_m"] = f.thickness_m;
    x["glass"] = f.glass;
    front_obj_index[fi] = static_cast<int>(front_objs.size());
    front_objs.push_back(std::move(o));
  }
  const bool hand_event = std::find(scene.events.begin(), scene.events.end(), "hand") != scene.events.end();
  for (std::size_t hi = 0; hi < scene.handles.size(); ++hi) {
    const HandleTruth& h = scene.handles[hi];
    const PartCoverage cov = MeasurePartCoverage(scene, cam, T, frame.left.part_id, h.part, 1);
    if (hi != 0 && cov.visible_px == 0) continue;
    ObjectResult o;
    o.class_name = "handle";
    Json& x = o.extra;
    if (cov.box) o.box = *cov.box; else x["box"] = nullptr;
    const Vector3d p1 = T * h.p1_world, v1 = R * h.v1_world, mp = T * h.mp_world;
    o.p1 = p1;
    o.v1 = v1;
    o.mp = mp;
    if (auto uv = ProjectIfInFront(cam, p1)) o.p1_img = *uv; else x["p1_img"] = nullptr;
    if (h.p2_world) {
      o.p2 = T * *h.p2_world;
      if (auto uv = ProjectIfInFront(cam, *o.p2)) o.p2_img = *uv; else x["p2_img"] = nullptr;
    } else {
      x["p2"] = nullptr;
      x["p2_img"] = nullptr;
    }
    if (h.axis_world) o.handle_axis = R * *h.axis_world; else x["handle_axis"] = nullptr;
    if (h.ends_world) o.ends = std::array<Vector3d, 2>{T * (*h.ends_world)[0], T * (*h.ends_world)[1]};
    else x["ends"] = nullptr;
    if (h.ip_world) {
      o.ip = T * *h.ip_world;
      if (auto uv = ProjectIfInFront(cam, *o.ip)) o.ip_img = *uv; else x["ip_img"] = nullptr;
    } else {
      x["ip"] = nullptr;
      x["ip_img"] = nullptr;
    }
    o.type = HandleTypeName(h.type);
    o.turn = h.turn.value_or("");  // "" is written as null
    o.visible = cov.visible;
    // KMR iiwa handle frame: origin p1, z = door normal toward the camera side (out of the
    // handle's face), y = up in the door plane, x = y × z.
    const Vector3d n_out = R * scene.fronts[h.front].outward_normal_world;
    o.task_frame = MakePose(FrameZUp(n_out, up_cam), p1);
    // ARMAR task frame: origin M_p, z = N_p, x along the handle, y = z × x.
    if (o.handle_axis) {
      Matrix3d Ra;
      const Vector3d z = n_out.normalized();
      const Vector3d xa = (*o.handle_axis - o.handle_axis->dot(z) * z).normalized();
      Ra.col(0) = xa;
      Ra.col(1) = z.cross(xa);
      Ra.col(2) = z;
      x["task_frame_mp"] = ToJson(MakePose(Ra, mp));
    } else {
      x["task_frame_mp"] = nullptr;
    }
    x["target"] = hi == 0;
    x["visible_px"] = cov.visible_px;
    x["truncated"] = cov.truncated;
    x["proud_m"] = h.proud_m;
    x["length_m"] = h.length_m;
    x["occluded_by_hand"] = hi == 0 && hand_event;
    handle_front.push_back(h.front);
    handle_objs.push_back(std::move(o));
  }
  const int nh = static_cast<int>(handle_objs.size());
  for (std::size_t i = 0; i < handle_objs.size(); ++i) {
    const int fo = front_obj_index[handle_front[i]];
    handle_objs[i].extra["front"] = fo >= 0 ? Json(nh + fo) : Json(nullptr);
  }
  std::vector<ObjectResult> objects = std::move(handle_objs);
  for (auto& o : front_objs) objects.push_back(std::move(o));
  fr.objects = std::move(objects);

  // Door block: the target front.
  const FrontTruth& f = scene.fronts.front();
  DoorResult d;
  d.plane = FacePlaneInCamera(f, T);
  d.normal_at_handle = R * f.outward_normal_world;
  if (f.hinged) {
    Vector3d hp = f.hinge_point_world;
    hp.z() = scene.handles.front().p1_world.z();  // hinge-axis point at the handle's height
    d.hinge_point = T * hp;
    d.hinge_direction = up_cam;
    d.angle_rad = f.angle_rad;
    d.extra["hinge_side"] = f.hinge_side;
    d.extra["swing"] = f.opens_toward_camera ? "pull" : "push";
  } else {
    d.extra["opening_m"] = f.opening_m;
  }
  d.extra["part"] = FrontPartName(f.kind);
  d.extra["object"] = front_obj_index[0] >= 0 ? Json(nh + front_obj_index[0]) : Json(nullptr);
  fr.door = d;

  Json& e = fr.extra;
  e["kind"] = SceneKindName(scene.kind);
  e["sequence"] = options.sequence.enabled;
  e["events"] = scene.events;
  e["cameras_covered"] = scene.cameras_covered;
  if (options.sensors.stereo) e["right_image"] = "frames/" + frame.stem + "_right.png";
  if (options.sensors.depth) e["depth_image"] = "frames/" + frame.stem + "_depth.png";
  if (options.sensors.laser) e["scan"] = "frames/" + frame.stem + "_scan.csv";
  if (options.sensors.cloud) e["cloud"] = "frames/" + frame.stem + "_cloud.pcd";
  const Isometry3d world_from_camera = T.inverse();
  e["camera_in_world"] = Vec3(world_from_camera.translation());
  return fr;
}

SynthFrame RenderSynthFrame(const SynthOptions& options, const SynthRig& rig, int index) {
  options.Validate();
  if (index < 0 || index >= options.frames)
    throw std::invalid_argument("RenderSynthFrame: frame " + std::to_string(index) + " outside [0, " +
                                std::to_string(options.frames) + ")");
  SynthFrame fr;
  fr.index = index;
  fr.stem = Stem(index);
  fr.scene = MakeScene(options.scene, options.sequence, rig, options.seed, index, options.frames);
  fr.camera_from_world = rig.CameraFromWorld(fr.scene.world_from_base);
  const std::uint64_t idx = static_cast<std::uint64_t>(index);
  fr.left = RenderCamera(fr.scene, rig.rig.left, fr.camera_from_world, options.render,
                         MixSeed(options.seed, kNoiseStream, 2 * idx), options.sensors.depth);
  if (options.sensors.stereo && rig.rig.right && rig.rig.right_from_left) {
    fr.right = RenderCamera(fr.scene, *rig.rig.right, *rig.rig.right_from_left * fr.camera_from_world, options.render,
                            MixSeed(options.seed, kNoiseStream, 2 * idx + 1), false);
  }
  if (options.sensors.laser) {
    const Isometry3d world_from_laser = fr.scene.world_from_base * rig.base_from_laser;
    fr.scan = RenderLaserScan(fr.scene, world_from_laser, options.render, MixSeed(options.seed, kNoiseStream + 1, idx));
  }
  fr.truth = MakeTruth(options, rig, fr);
  return fr;
}

void WriteSynthDataset(const SynthOptions& options, const std::filesystem::path& out_dir,
                       const std::function<void(int, int)>& progress) {
  options.Validate();
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(out_dir / "frames", ec);
  if (ec) throw std::runtime_error(out_dir.string() + ": cannot create output folder: " + ec.message());
  const SynthRig rig = MakeSynthRig(options);
  SaveRig(rig.rig, out_dir / "rig.yaml");
  JsonlWriter truth(out_dir / "truth.jsonl");
  // Sequences: the simulated hand trajectory (SequenceOptions::frame_rate_hz, hand_sigma_m), its
  // own generator so the images do not depend on it.
  std::ofstream hand;
  std::mt19937_64 hand_rng(options.seed ^ 0x68616e64ULL);  // "hand"
  std::normal_distribution<double> hand_noise(0.0, 1.0);
  if (options.sequence.enabled) {
    hand.open(out_dir / "hand.csv");
    if (!hand) throw std::runtime_error((out_dir / "hand.csv").string() + ": cannot write");
    hand << "# simulated hand trajectory (ajar synth --sequence): the true handle midpoint M_p in the left camera frame + "
         << options.sequence.hand_sigma_m << " m Gaussian noise per axis, at " << options.sequence.frame_rate_hz << " Hz\n"
         << "t_s,x,y,z\n";
    hand.precision(9);
  }
  const std::vector<int> png = {cv::IMWRITE_PNG_COMPRESSION, options.png_compression};
  auto write = [&](const fs::path& p, const cv::Mat& m) { WriteImageFile(p, m, png); };
  for (int i = 0; i < options.frames; ++i) {
    const SynthFrame f = RenderSynthFrame(options, rig, i);
    const fs::path base = out_dir / "frames" / f.stem;
    write(base.string() + ".png", f.left.bgr);
    if (f.right) write(base.string() + "_right.png", f.right->bgr);
    if (options.sensors.depth) {
      cv::Mat mm(f.left.depth_m.size(), CV_16UC1);
      for (int r = 0; r < mm.rows; ++r) {
        const float* s = f.left.depth_m.ptr<float>(r);
        auto* d = mm.ptr<std::uint16_t>(r);
        for (int c = 0; c < mm.cols; ++c)
          d[c] = (std::isfinite(s[c]) && s[c] > 0.0f && s[c] < 65.5f) ? static_cast<std::uint16_t>(std::lround(s[c] * 1000.0f)) : 0;
      }
      write(base.string() + "_depth.png", mm);
    }
    if (f.scan) SaveLaserScanCsv(*f.scan, base.string() + "_scan.csv");
    if (options.sensors.cloud) {
      const PinholeCamera& cam = rig.rig.left;
      std::vector<Vector3d> pts;
      for (int v = 0; v < cam.height; ++v)
        for (int u = 0; u < cam.width; ++u) {
          const float z = f.left.depth_m.at<float>(v, u);
          if (!std::isfinite(z)) continue;
          const double zm = std::lround(z * 1000.0f) / 1000.0;  // as the depth PNG holds it
          pts.emplace_back((u - cam.cx) / cam.fx * zm, (v - cam.cy) / cam.fy * zm, zm);
        }
      Eigen::Matrix3Xd m(3, static_cast<Eigen::Index>(pts.size()));
      for (std::size_t k = 0; k < pts.size(); ++k) m.col(static_cast<Eigen::Index>(k)) = pts[k];
      SavePcd(m, base.string() + "_cloud.pcd");
    }
    truth.Write(f.truth);
    if (hand && f.truth.objects && !f.truth.objects->empty() && f.truth.objects->front().mp) {
      const double sg = options.sequence.hand_sigma_m;
      const double nx = hand_noise(hand_rng), ny = hand_noise(hand_rng), nz = hand_noise(hand_rng);  // in this order
      const Vector3d p = *f.truth.objects->front().mp + sg * Vector3d(nx, ny, nz);
      hand << i / options.sequence.frame_rate_hz << "," << p.x() << "," << p.y() << "," << p.z() << "\n";
    }
    if (progress) progress(i + 1, options.frames);
  }
}

}  // namespace ajar::synth
