// The Python module `qrlandmark` (pybind11): payload, marker, imaging, detect, pose, calibration and map
// stages with plain Python results (dicts, lists, str) and NumPy arrays. docs/python.md.
//
// Images: NumPy uint8 arrays, H x W (grey) or H x W x 3 (BGR), any row stride; wrapped as a cv::Mat
// without copying when each row's pixels are contiguous (element strides 1, or 3 and 1), else copied.
// Errors: qrl::Error (and everything derived from it) becomes qrlandmark.Error, a ValueError; payload
// errors carry .field and .offset.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>
#include <optional>
#include <string>
#include <vector>

#include "qrlandmark/calib.hpp"
#include "qrlandmark/camera.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/detect.hpp"
#include "qrlandmark/imaging.hpp"
#include "qrlandmark/map.hpp"
#include "qrlandmark/marker.hpp"
#include "qrlandmark/payload.hpp"
#include "qrlandmark/pose.hpp"

namespace py = pybind11;
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

py::object g_error;  // qrlandmark.Error

// ---------------------------------------------------------------- conversions
[[noreturn]] void raise_parse_error(const qrl::payload::ParseError& e, const std::string& what) {
  py::object exc = g_error(what + ": " + e.to_string());
  exc.attr("field") = e.field;
  exc.attr("offset") =
      e.offset == qrl::payload::ParseError::kNoOffset ? py::object(py::none()) : py::int_(e.offset);
  PyErr_SetObject(g_error.ptr(), exc.ptr());
  throw py::error_already_set();
}

py::object to_python(const json& j) {
  switch (j.type()) {
    case json::value_t::null:
      return py::none();
    case json::value_t::boolean:
      return py::bool_(j.get<bool>());
    case json::value_t::number_integer:
      return py::int_(j.get<std::int64_t>());
    case json::value_t::number_unsigned:
      return py::int_(j.get<std::uint64_t>());
    case json::value_t::number_float:
      return py::float_(j.get<double>());
    case json::value_t::string:
      return py::str(j.get<std::string>());
    case json::value_t::array: {
      py::list l;
      for (const auto& v : j) l.append(to_python(v));
      return l;
    }
    case json::value_t::object: {
      py::dict d;
      for (const auto& [k, v] : j.items()) d[py::str(k)] = to_python(v);
      return d;
    }
    default:
      return py::none();
  }
}

json to_json(const py::handle& o) {
  if (o.is_none()) return nullptr;
  if (py::isinstance<py::bool_>(o)) return o.cast<bool>();
  if (py::isinstance<py::int_>(o)) return o.cast<std::int64_t>();
  if (py::isinstance<py::float_>(o)) return o.cast<double>();
  if (py::isinstance<py::str>(o)) return o.cast<std::string>();
  if (py::isinstance<py::dict>(o)) {
    json j = json::object();
    for (auto [k, v] : o.cast<py::dict>()) j[py::str(k).cast<std::string>()] = to_json(v);
    return j;
  }
  if (py::isinstance<py::list>(o) || py::isinstance<py::tuple>(o)) {
    json j = json::array();
    for (auto v : o) j.push_back(to_json(v));
    return j;
  }
  throw qrl::Error("payload dict: unsupported value of type " + py::str(o.get_type()).cast<std::string>());
}

// A payload given as text (parsed strictly) or as a dict of the JSON schema (docs/payload.md).
qrl::payload::Payload payload_of(const py::object& payload) {
  if (py::isinstance<py::str>(payload)) {
    auto r = qrl::payload::parse(payload.cast<std::string>());
    if (!r) raise_parse_error(r.error, "payload");
    return *r.value;
  }
  auto r = qrl::payload::from_json(to_json(payload));
  if (!r) raise_parse_error(r.error, "payload");
  return *r.value;
}

std::string text_of(const py::object& payload) {
  if (py::isinstance<py::str>(payload)) return payload.cast<std::string>();
  auto e = qrl::payload::encode(payload_of(payload));
  if (!e) raise_parse_error(e.error, "payload");
  return e.value->text;
}

py::array_t<double> vec(const Eigen::VectorXd& v) {
  py::array_t<double> a(v.size());
  for (Eigen::Index i = 0; i < v.size(); ++i) a.mutable_at(i) = v(i);
  return a;
}

py::array_t<double> mat(const Eigen::MatrixXd& m) {
  py::array_t<double> a({m.rows(), m.cols()});
  for (Eigen::Index r = 0; r < m.rows(); ++r)
    for (Eigen::Index c = 0; c < m.cols(); ++c) a.mutable_at(r, c) = m(r, c);
  return a;
}

py::dict pose_dict(const Eigen::Isometry3d& T) {
  py::dict d;
  d["R"] = mat(T.linear());
  d["t"] = vec(T.translation());
  return d;
}

Eigen::Isometry3d pose_of(const py::object& o) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  if (py::isinstance<py::dict>(o)) {
    T.linear() = o["R"].cast<Eigen::Matrix3d>();
    T.translation() = o["t"].cast<Eigen::Vector3d>();
  } else {
    const Eigen::Matrix4d M = o.cast<Eigen::Matrix4d>();
    T.matrix() = M;
  }
  if (!((T.linear().transpose() * T.linear() - Eigen::Matrix3d::Identity()).norm() < 1e-6) ||
      !(T.linear().determinant() > 0))
    throw qrl::Error("pose: R is not a rotation matrix");
  return T;
}

py::array_t<double> corners_array(const std::array<Eigen::Vector2d, 4>& c) {
  py::array_t<double> a({4, 2});
  for (int i = 0; i < 4; ++i) a.mutable_at(i, 0) = c[i].x(), a.mutable_at(i, 1) = c[i].y();
  return a;
}

// The NumPy image as a cv::Mat: a view of its buffer when every row is contiguous, else a copy.
struct ImageView {
  py::array keep;  // the array whose buffer the Mat views
  cv::Mat mat;
};
ImageView image_view(const py::array& image) {
  if (!py::isinstance<py::array_t<std::uint8_t>>(image) || image.dtype().kind() != 'u' ||
      image.itemsize() != 1)
    throw qrl::Error("image: need a uint8 array, got dtype " + py::str(image.dtype()).cast<std::string>());
  const int nd = static_cast<int>(image.ndim());
  if (nd != 2 && !(nd == 3 && (image.shape(2) == 3 || image.shape(2) == 1)))
    throw qrl::Error("image: need shape (H, W) grey or (H, W, 3) BGR");
  const int channels = nd == 2 ? 1 : static_cast<int>(image.shape(2));
  const bool rows_contiguous =
      image.strides(0) > 0 && image.strides(1) == channels && (nd == 2 || image.strides(2) == 1);
  ImageView v;
  v.keep = rows_contiguous
               ? image
               : py::array(py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>(image));
  const int type = channels == 1 ? CV_8UC1 : CV_8UC3;
  v.mat = cv::Mat(static_cast<int>(image.shape(0)), static_cast<int>(image.shape(1)), type,
                  const_cast<void*>(v.keep.data()), static_cast<std::size_t>(v.keep.strides(0)));
  return v;
}

py::array to_numpy(const cv::Mat& m) {
  cv::Mat c = m.isContinuous() ? m : m.clone();
  std::vector<py::ssize_t> shape{c.rows, c.cols};
  if (c.channels() > 1) shape.push_back(c.channels());
  py::array_t<std::uint8_t> a(shape);
  std::memcpy(a.mutable_data(), c.data, c.total() * c.elemSize());
  return a;
}

const qrl::camera::Camera& camera_or_paper(const std::optional<qrl::camera::Camera>& c) {
  static const qrl::camera::Camera paper = qrl::camera::paper_camera();
  return c ? *c : paper;
}

// The fields a pose estimate gives, shared by locate's landmarks and estimate_pose; `ambiguous` is
// the caller's (the detector decides with the ring, estimate_pose from the corners alone).
void add_pose_fields(py::dict& d, const qrl::pose::PoseEstimate& e, bool ambiguous) {
  d["R"] = mat(e.best.cam_T_landmark.linear());
  d["t"] = vec(e.best.cam_T_landmark.translation());
  d["reprojection_error_px"] = e.best.rms_error_px;
  d["covariance"] = mat(e.covariance);
  d["ambiguous"] = ambiguous;
  d["alternative_probability"] = e.alternative_probability;
  if (e.alternative) {
    py::dict alt = pose_dict(e.alternative->cam_T_landmark);
    alt["reprojection_error_px"] = e.alternative->rms_error_px;
    d["alternative"] = alt;
  } else {
    d["alternative"] = py::none();
  }
}

py::dict landmark_dict(const qrl::detect::Landmark& lm) {
  py::dict d;
  d["stage"] = qrl::detect::to_string(lm.stage);
  d["ring_center_px"] = vec(lm.ring_center_px);
  d["range_m"] = lm.range_m;
  d["bearing"] = vec(lm.bearing);
  if (lm.stage != qrl::detect::Stage::Rings) {
    d["corners_px"] = corners_array(lm.corners_px);
    d["line_fit_rms_px"] = lm.line_fit_rms_px;
  }
  if (lm.pose && lm.pose->ok()) {
    const auto& e = *lm.pose;
    add_pose_fields(d, e, lm.ambiguous);  // the detector's call on the ambiguity (the ring decides)
    d["camera_in_landmark"] = vec(e.best.cam_T_landmark.inverse().translation());
  }
  d["payload"] = lm.payload_text.empty() ? py::object(py::none()) : py::object(py::str(lm.payload_text));
  d["fields"] = lm.fields ? to_python(qrl::payload::to_json(*lm.fields)) : py::object(py::none());
  d["read_error"] = lm.read_error;
  return d;
}

py::dict pose_estimate_dict(const qrl::pose::PoseEstimate& e) {
  py::dict d;
  d["ok"] = e.ok();
  d["failure"] = e.failure;
  if (!e.ok()) return d;
  add_pose_fields(d, e, e.ambiguous);
  return d;
}

qrl::detect::Options detect_options(double scale, bool decode) {
  qrl::detect::Options o;
  o.geometry.scale = scale;
  o.decode = decode;
  if (std::string why = o.validate(); !why.empty()) throw qrl::Error("scale: " + why);
  return o;
}

py::dict detections_dict(const qrl::detect::Detections& d) {
  py::dict out;
  py::list lms;
  for (const auto& lm : d.landmarks) lms.append(landmark_dict(lm));
  out["landmarks"] = lms;
  py::dict t;
  t["prepare"] = d.timing.prepare, t["rings"] = d.timing.rings, t["frame"] = d.timing.frame;
  t["pose"] = d.timing.pose, t["read"] = d.timing.read, t["total"] = d.timing.total;
  out["timing_ms"] = t;
  return out;
}

// ---------------------------------------------------------------- video
class Video {
 public:
  Video(const py::object& source, std::optional<qrl::camera::Camera> camera, double scale, bool decode,
        bool temporal, int max_frames)
      : camera_(camera_or_paper(camera)), options_(detect_options(scale, decode)), max_frames_(max_frames) {
    if (max_frames < 0) throw qrl::Error("max_frames must be >= 0");
    if (py::isinstance<py::int_>(source)) {
      const int dev = source.cast<int>();
      if (!cap_.open(dev, cv::CAP_V4L2)) throw qrl::Error("cannot open camera device " + std::to_string(dev));
    } else {
      const std::string path = py::str(source).cast<std::string>();
      if (!fs::exists(path)) throw qrl::Error("video '" + path + "': no such file");
      if (!cap_.open(path)) throw qrl::Error("cannot open the video '" + path + "'");
    }
    fps_ = cap_.get(cv::CAP_PROP_FPS);
    if (!(fps_ > 0 && fps_ < 1000)) fps_ = 30.0;
    if (temporal) filter_.emplace();
  }
  py::dict next() {
    cv::Mat frame;
    bool got;
    {
      py::gil_scoped_release release;
      got = (max_frames_ == 0 || index_ < max_frames_) && cap_.read(frame) && !frame.empty();
    }
    if (!got) throw py::stop_iteration();
    qrl::detect::Detections d;
    {
      py::gil_scoped_release release;
      d = qrl::detect::detect(frame, camera_, options_);
    }
    py::dict out = detections_dict(d);
    out["frame"] = index_++;
    out["time_s"] = (index_ - 1) / fps_;
    out["image"] = to_numpy(frame);
    if (filter_) {
      const qrl::detect::Landmark* lm = nullptr;
      for (const auto& l : d.landmarks)
        if (l.pose && l.pose->ok()) {
          if (!lm ||
              (filter_->tracking() && (l.pose->best.cam_T_landmark.translation() - last_t_).norm() <
                                          (lm->pose->best.cam_T_landmark.translation() - last_t_).norm()))
            lm = &l;
        }
      auto f = filter_->update(lm ? &*lm->pose : nullptr, 1.0 / fps_);
      if (f) {
        last_t_ = f->cam_T_landmark.translation();
        py::dict t = pose_dict(f->cam_T_landmark);
        t["landmark"] = static_cast<int>(lm - d.landmarks.data());
        t["took_alternative"] = f->took_alternative;
        t["new_track"] = f->new_track;
        t["track_frames"] = f->track_frames;
        out["temporal"] = t;
      } else {
        out["temporal"] = py::none();
      }
    }
    return out;
  }
  double fps() const { return fps_; }

 private:
  cv::VideoCapture cap_;
  qrl::camera::Camera camera_;
  qrl::detect::Options options_;
  std::optional<qrl::detect::TemporalFilter> filter_;
  Eigen::Vector3d last_t_ = Eigen::Vector3d::Zero();
  double fps_ = 30;
  int max_frames_ = 0, index_ = 0;
};

}  // namespace

PYBIND11_MODULE(qrlandmark, m) {
  m.doc() =
      "qrlandmark: QR-code artificial landmarks for indoor service robots (C++ library, Python bindings).\n\n"
      "Stages: payload (encode, parse, describe), marker (generate), imaging (render, view_pose),\n"
      "detect (locate, Video), pose (estimate_pose), calibration (calibrate_intrinsics), map (build_grid).\n"
      "Images are NumPy uint8 arrays, (H, W) grey or (H, W, 3) BGR. Poses are dicts with R (3x3) and t (3)\n"
      "for cam_T_landmark: p_cam = R p_landmark + t, metres. Errors raise qrlandmark.Error (a ValueError).\n"
      "docs/python.md has a quick start.";
  g_error = py::exception<qrl::Error>(m, "Error", PyExc_ValueError);
  m.attr("Error").attr("__doc__") =
      "Raised for bad input: a malformed payload (with .field and .offset naming where), an image of the "
      "wrong "
      "type, an unreadable file, invalid options. The message is the library's.";
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const qrl::Error& e) {
      py::object exc = g_error(e.what());
      exc.attr("field") = py::none();
      exc.attr("offset") = py::none();
      PyErr_SetObject(g_error.ptr(), exc.ptr());
    }
  });
  m.attr("__version__") = "0.1.0";

  // ------------------------------------------------------------ camera
  py::class_<qrl::camera::Camera>(m, "Camera",
                                  "Pinhole camera with plumb_bob distortion (pixel centres at integers).")
      .def(py::init([](int width, int height, const Eigen::Matrix3d& K, std::vector<double> dist,
                       std::string name) {
             qrl::camera::Camera c;
             c.width = width, c.height = height, c.K = K, c.name = name;
             if (dist.size() != 5 && !dist.empty())
               throw qrl::Error("dist: need 5 values (k1, k2, p1, p2, k3)");
             for (std::size_t i = 0; i < dist.size(); ++i) c.dist[i] = dist[i];
             if (std::string why = c.validate(); !why.empty()) throw qrl::Error("camera: " + why);
             return c;
           }),
           py::arg("width"), py::arg("height"), py::arg("K"), py::arg("dist") = std::vector<double>{},
           py::arg("name") = "camera",
           "A camera of width x height pixels, intrinsics K (3x3), distortion dist.")
      .def_static("paper", &qrl::camera::paper_camera, "The paper's camera: 640x480, f = 865.1 / 857.9 px.")
      .def_static(
          "read", [](const fs::path& p) { return qrl::camera::read_camera_info(p); }, py::arg("path"),
          "Reads a ROS camera_info YAML file.")
      .def(
          "write",
          [](const qrl::camera::Camera& c, const fs::path& p) { qrl::camera::write_camera_info(c, p); },
          py::arg("path"), "Writes the camera as ROS camera_info YAML (atomically).")
      .def_readwrite("name", &qrl::camera::Camera::name)
      .def_readwrite("width", &qrl::camera::Camera::width)
      .def_readwrite("height", &qrl::camera::Camera::height)
      .def_property(
          "K", [](const qrl::camera::Camera& c) { return mat(c.K); },
          [](qrl::camera::Camera& c, const Eigen::Matrix3d& K) { c.K = K; }, "Intrinsics (3x3).")
      .def_property(
          "dist",
          [](const qrl::camera::Camera& c) { return std::vector<double>(c.dist.begin(), c.dist.end()); },
          [](qrl::camera::Camera& c, const std::vector<double>& d) {
            if (d.size() != 5) throw qrl::Error("dist: need 5 values (k1, k2, p1, p2, k3)");
            std::copy(d.begin(), d.end(), c.dist.begin());
          },
          "plumb_bob distortion (k1, k2, p1, p2, k3).")
      .def(
          "project", [](const qrl::camera::Camera& c, const Eigen::Vector3d& p) { return vec(c.project(p)); },
          py::arg("p_cam"), "Pixel of a point in the optical frame (with distortion).")
      .def("__repr__", [](const qrl::camera::Camera& c) {
        return "<qrlandmark.Camera '" + c.name + "' " + std::to_string(c.width) + "x" +
               std::to_string(c.height) + ">";
      });

  // ------------------------------------------------------------ payload
  m.def(
      "parse",
      [](const std::string& text) {
        auto r = qrl::payload::parse(text);
        if (!r) raise_parse_error(r.error, "parse");
        return to_python(qrl::payload::to_json(*r.value));
      },
      py::arg("text"),
      "Parses a payload text strictly (object 'Ob_Mark:...' or navigation 'xy:...') into a dict of the JSON\n"
      "schema of docs/payload.md (kind, and the fields in cm). Raises qrlandmark.Error naming the field\n"
      "(.field, .offset) for malformed text.");
  m.def(
      "encode",
      [](const py::object& payload) {
        auto e = qrl::payload::encode(payload_of(payload));
        if (!e) raise_parse_error(e.error, "encode");
        py::dict d;
        d["text"] = e.value->text;
        d["warnings"] = e.value->warnings;
        return d;
      },
      py::arg("payload"),
      "Encodes a payload dict (the JSON schema of docs/payload.md, e.g. {'kind': 'object', 'id': 1, 'name':\n"
      "'fridge', ...}) to its exact fixed-width text. Returns {'text': str, 'warnings': [str]} (names "
      "longer\n"
      "than 8 characters are abbreviated with a warning). Raises qrlandmark.Error naming the bad field.");
  m.def(
      "describe", [](const std::string& text) { return qrl::marker::describe_payload(text); },
      py::arg("text"), "Human-readable lines describing a payload text (never raises).");

  // ------------------------------------------------------------ marker
  m.def(
      "generate",
      [](const py::object& payload, const fs::path& path, double scale, const std::string& ring_colour,
         double dpi, const std::string& paper, bool landscape, bool caption) {
        qrl::marker::Geometry g;
        g.scale = scale;
        if (std::string why = g.validate(); !why.empty()) throw qrl::Error("scale: " + why);
        const qrl::marker::Pattern pattern(text_of(payload), g, qrl::marker::parse_colour(ring_colour));
        std::string ext = path.extension().string();
        for (auto& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
        py::gil_scoped_release release;
        if (ext == ".pdf") {
          qrl::marker::PrintOptions po;
          po.paper = paper, po.landscape = landscape, po.caption = caption;
          qrl::marker::write_pdf(pattern, path, po);
        } else if (ext == ".svg") {
          qrl::marker::write_svg(pattern, path);
        } else if (ext == ".png") {
          qrl::marker::write_png(pattern, path, dpi);
        } else {
          throw qrl::Error("generate: '" + path.string() + "': the extension must be .pdf, .svg or .png");
        }
      },
      py::arg("payload"), py::arg("path"), py::arg("scale") = 1.0, py::arg("ring_colour") = "black",
      py::arg("dpi") = 600.0, py::arg("paper") = "A3", py::arg("landscape") = false,
      py::arg("caption") = true,
      "Writes the printable landmark for a payload (text or dict) to path (.pdf at true scale on `paper`, "
      ".svg,\n"
      ".png at `dpi`), atomically. scale 1 = the standard's 14.3 cm frame; ring_colour a name or '#rrggbb'.");

  // ------------------------------------------------------------ imaging
  m.def(
      "view_pose",
      [](double distance, double yaw_deg, double pitch_deg, double roll_deg, const Eigen::Vector2d& offset_px,
         std::optional<qrl::camera::Camera> camera) {
        const auto& cam = camera_or_paper(camera);
        return pose_dict(qrl::imaging::view_pose(distance, qrl::deg2rad(yaw_deg), qrl::deg2rad(pitch_deg),
                                                 qrl::deg2rad(roll_deg), offset_px, &cam));
      },
      py::arg("distance"), py::arg("yaw_deg") = 0.0, py::arg("pitch_deg") = 0.0, py::arg("roll_deg") = 0.0,
      py::arg("offset_px") = Eigen::Vector2d::Zero(), py::arg("camera") = py::none(),
      "cam_T_landmark {'R', 't'} of a landmark at `distance` m on the ray through the principal point +\n"
      "offset_px, turned by yaw (about its vertical axis), pitch and roll (degrees); all 0 = head-on.");
  m.def(
      "render",
      [](const py::object& payload, const py::object& pose, std::optional<qrl::camera::Camera> camera,
         double scale, double noise, double blur, const std::string& background, bool color,
         std::uint64_t seed, int jpeg_quality) {
        const auto& cam = camera_or_paper(camera);
        qrl::marker::Geometry g;
        g.scale = scale;
        const qrl::marker::Pattern pattern(text_of(payload), g);
        qrl::imaging::RenderOptions o;
        o.noise_sigma = noise;
        o.defocus_sigma_px = blur;
        o.color = color;
        o.seed = seed;
        o.jpeg_quality = jpeg_quality;
        if (background == "clutter")
          o.background = qrl::imaging::Background::Clutter;
        else if (background != "flat")
          throw qrl::Error("background: 'flat' or 'clutter', not '" + background + "'");
        const qrl::imaging::SceneLandmark scene{&pattern, pose_of(pose)};
        qrl::imaging::Rendered r;
        {
          py::gil_scoped_release release;
          r = qrl::imaging::render(cam, scene, o);
        }
        const auto& t = r.truth[0];
        py::dict truth = pose_dict(t.cam_T_landmark);
        truth["corners_px"] = corners_array(t.corners_px);
        truth["ring_center_px"] = vec(t.ring_center_px);
        truth["in_view"] = t.in_view;
        return py::make_tuple(to_numpy(r.image), truth);
      },
      py::arg("payload"), py::arg("cam_T_landmark"), py::arg("camera") = py::none(), py::arg("scale") = 1.0,
      py::arg("noise") = 0.0, py::arg("blur") = 0.0, py::arg("background") = "flat", py::arg("color") = false,
      py::arg("seed") = 0, py::arg("jpeg_quality") = 0,
      "Renders the landmark of a payload (text or dict) at cam_T_landmark ({'R', 't'} as from view_pose, or "
      "a\n"
      "4x4 matrix) with exact anti-aliasing. noise: read noise std dev (grey levels); blur: defocus sigma "
      "(px);\n"
      "background 'flat' or 'clutter'; color: BGR output. Returns (image, truth) with truth = {'R', 't',\n"
      "'corners_px' (4x2, P1..P4), 'ring_center_px', 'in_view'}.");

  // ------------------------------------------------------------ detect
  m.def(
      "locate",
      [](const py::array& image, std::optional<qrl::camera::Camera> camera, double scale, bool decode) {
        const ImageView v = image_view(image);
        const auto& cam = camera_or_paper(camera);
        const qrl::detect::Options o = detect_options(scale, decode);
        qrl::detect::Detections d;
        {
          py::gil_scoped_release release;
          d = qrl::detect::detect(v.mat, cam, o);
        }
        py::list out;
        for (const auto& lm : d.landmarks) {
          py::dict l = landmark_dict(lm);
          l["time_ms"] = d.timing.total;
          out.append(l);
        }
        return out;
      },
      py::arg("image"), py::arg("camera") = py::none(), py::arg("scale") = 1.0, py::arg("decode") = true,
      "Finds, localises and reads the landmarks in a uint8 image ((H, W) grey or (H, W, 3) BGR; any row "
      "stride,\n"
      "viewed without a copy when each row is contiguous). Returns a list of dicts, one per landmark: "
      "'stage'\n"
      "('rings', 'frame' or 'decoded'), 'ring_center_px', 'range_m', 'bearing', and from the frame stage on\n"
      "'corners_px' (4x2, P1..P4), 'R' (3x3), 't' (3) of cam_T_landmark, 'covariance' (6x6: x, y, z, rot x,\n"
      "rot y, rot z), 'reprojection_error_px', 'ambiguous', 'alternative' (the other branch or None),\n"
      "'payload' (text or None), 'fields' (parsed payload dict or None), 'read_error', 'time_ms'.");
  py::class_<Video>(
      m, "Video",
      "Frames of a video file or a camera device, located one by one: iterate to get one dict per\n"
      "frame: 'frame', 'time_s', 'image', 'landmarks' (as locate()), 'timing_ms', and with\n"
      "temporal=True 'temporal' (the followed landmark's filtered pose {'R', 't', 'landmark',\n"
      "'took_alternative', 'new_track', 'track_frames'} or None; docs/video.md).")
      .def(py::init<const py::object&, std::optional<qrl::camera::Camera>, double, bool, bool, int>(),
           py::arg("source"), py::arg("camera") = py::none(), py::arg("scale") = 1.0,
           py::arg("decode") = true, py::arg("temporal") = false, py::arg("max_frames") = 0,
           "source: a video file path, or an int camera device number (OpenCV videoio).")
      .def("__iter__", [](Video& v) -> Video& { return v; })
      .def("__next__", &Video::next)
      .def_property_readonly("fps", &Video::fps, "Frame rate of the stream (30 when it does not say).");

  // ------------------------------------------------------------ pose
  m.def(
      "estimate_pose",
      [](const Eigen::MatrixX2d& corners_px, std::optional<qrl::camera::Camera> camera, double side_m,
         double sigma_px) {
        if (corners_px.rows() != 4)
          throw qrl::Error("corners_px: need 4 rows (P1..P4), got " + std::to_string(corners_px.rows()));
        const auto& cam = camera_or_paper(camera);
        std::array<Eigen::Vector2d, 4> img;
        for (int i = 0; i < 4; ++i) {
          auto u = cam.undistort_pixel(corners_px.row(i).transpose());
          if (!u.converged)
            throw qrl::Error("corners_px: corner P" + std::to_string(i + 1) + " cannot be undistorted");
          img[i] = u.point;
        }
        const auto P = qrl::pose::square_corners(side_m);
        qrl::pose::PlaneObservations obs{img, P, cam.K};
        qrl::pose::RefineOptions ro;
        ro.pixel_sigma = sigma_px;
        if (std::string why = ro.validate(); !why.empty()) throw qrl::Error("sigma_px: " + why);
        return pose_estimate_dict(qrl::pose::estimate(obs, ro));
      },
      py::arg("corners_px"), py::arg("camera") = py::none(), py::arg("side_m") = qrl::pose::kPaperFrameSide,
      py::arg("sigma_px") = 0.5,
      "The landmark's pose from its frame's 4 corners P1..P4 (4x2, distorted pixels): the paper's "
      "homography\n"
      "decomposition, Levenberg-Marquardt refinement, both ambiguity branches. Returns {'ok', 'failure', "
      "'R',\n"
      "'t', 'reprojection_error_px', 'covariance' (6x6), 'ambiguous', 'alternative_probability', "
      "'alternative'}.");

  // ------------------------------------------------------------ calibration
  m.def(
      "calibrate_intrinsics",
      [](const std::vector<fs::path>& images, int cols, int rows, double square) {
        qrl::calib::Chessboard board;
        board.cols = cols, board.rows = rows, board.square = square;
        if (std::string why = board.validate(); !why.empty()) throw qrl::Error("chessboard: " + why);
        qrl::calib::IntrinsicsResult r;
        {
          py::gil_scoped_release release;
          r = qrl::calib::calibrate_intrinsics(images, board);
        }
        py::dict d;
        d["ok"] = r.ok();
        d["failure"] = r.failure;
        d["camera"] = r.camera;
        d["rms_px"] = r.rms_px;
        d["used_views"] = r.used_views;
        d["views_without_board"] = r.views_without_board;
        d["intrinsics_std"] = std::vector<double>(r.intrinsics_std.begin(), r.intrinsics_std.end());
        py::list views;
        for (const auto& v : r.views) {
          py::dict vd;
          vd["name"] = v.name;
          vd["board_found"] = v.board_found;
          vd["rms_px"] = v.rms_px;
          views.append(vd);
        }
        d["views"] = views;
        return d;
      },
      py::arg("images"), py::arg("cols") = 7, py::arg("rows") = 7, py::arg("square") = 0.0195,
      "Zhang's calibration (through OpenCV) from chessboard images (inner corners cols x rows, square side "
      "m).\n"
      "Returns {'ok', 'failure', 'camera' (Camera), 'rms_px', 'used_views', 'views_without_board',\n"
      "'intrinsics_std' (fx, fy, cx, cy, k1, k2, p1, p2, k3), 'views'}. Raises qrlandmark.Error for an\n"
      "unreadable image or images of different sizes.");

  // ------------------------------------------------------------ map
  py::class_<qrl::map::OccupancyGrid>(m, "OccupancyGrid",
                                      "Occupancy grid of a room (map frame: x east, y north, metres).")
      .def_readonly("resolution", &qrl::map::OccupancyGrid::resolution, "Cell side (m).")
      .def_readonly("width", &qrl::map::OccupancyGrid::width, "Cells along x.")
      .def_readonly("height", &qrl::map::OccupancyGrid::height, "Cells along y.")
      .def_property_readonly(
          "origin", [](const qrl::map::OccupancyGrid& g) { return vec(g.origin); },
          "Map (x, y) of the south-west corner of cell (0, 0).")
      .def_property_readonly(
          "cells",
          [](const qrl::map::OccupancyGrid& g) {
            py::array_t<std::uint8_t> a({g.height, g.width});
            for (int iy = 0; iy < g.height; ++iy)
              for (int ix = 0; ix < g.width; ++ix)
                a.mutable_at(iy, ix) = static_cast<std::uint8_t>(g.at(ix, iy));
            return a;
          },
          "Cells as a (height, width) uint8 array indexed [iy, ix], row 0 the southernmost:\n"
          "0 unknown, 1 free, 2 wall, 3 door, 4 object.")
      .def(
          "counts",
          [](const qrl::map::OccupancyGrid& g) {
            const auto c = g.counts();
            py::dict d;
            d["free"] = c.free, d["occupied"] = c.occupied, d["unknown"] = c.unknown;
            return d;
          },
          "Numbers of free, occupied and unknown cells.")
      .def(
          "write",
          [](const qrl::map::OccupancyGrid& g, const fs::path& stem) {
            const auto f = qrl::map::write_map(g, stem);
            py::dict d;
            d["yaml"] = f.yaml, d["pgm"] = f.pgm, d["png"] = f.png;
            return d;
          },
          py::arg("stem"),
          "Writes stem.yaml, stem.pgm and stem.png (ROS map_server / nav2) as one atomic update; returns the "
          "paths.");
  m.def(
      "build_grid",
      [](const py::object& payload, double resolution, double wall_thickness, int border_cells) {
        const qrl::payload::Payload p = payload_of(payload);
        const auto* nav = std::get_if<qrl::payload::NavigationLandmark>(&p);
        if (!nav)
          throw qrl::Error("build_grid: need a navigation payload ('xy:...'), got an object landmark");
        qrl::map::GridOptions o;
        o.resolution = resolution, o.wall_thickness = wall_thickness, o.border_cells = border_cells;
        const qrl::map::GridResult r = qrl::map::build_grid(*nav, o);
        py::dict d;
        d["grid"] = r.grid;
        d["map_T_landmark"] =
            r.map_T_landmark ? py::object(pose_dict(*r.map_T_landmark)) : py::object(py::none());
        d["warnings"] = r.warnings;
        py::list labels;
        for (const auto& l : r.labels) labels.append(py::make_tuple(l.text, vec(l.position)));
        d["labels"] = labels;
        return d;
      },
      py::arg("payload"), py::arg("resolution") = 0.05, py::arg("wall_thickness") = 0.10,
      py::arg("border_cells") = 1,
      "The occupancy grid of a navigation payload (text or dict; rules in docs/maps.md). Returns {'grid'\n"
      "(OccupancyGrid), 'map_T_landmark' (the placement item's pose or None), 'labels' [(name, (x, y))],\n"
      "'warnings'}.");
}
