#include <algorithm>
#include <cstdlib>
#include <iostream>
#include <vector>

#include <string_view>

#include "cli.hpp"
#include "eval_detect.hpp"
#include "qrlandmark/camera.hpp"
#include "qrlandmark/common.hpp"

namespace qrl::cli {
namespace {
std::vector<std::pair<int, Setup>>& registry() {
  static std::vector<std::pair<int, Setup>> r;
  return r;
}
}  // namespace

Registrar::Registrar(int order, Setup setup) { registry().emplace_back(order, std::move(setup)); }

CLI::App& group(CLI::App& parent, const std::string& name, const std::string& description) {
  for (CLI::App* sub : parent.get_subcommands([](CLI::App*) { return true; })) {
    if (sub->get_name() == name) return *sub;
  }
  CLI::App* sub = parent.add_subcommand(name, description);
  sub->require_subcommand(1);
  return *sub;
}

void warn(const std::string& message) { std::cerr << "qrlandmark: warning: " << message << "\n"; }

camera::Camera camera_flag(const std::string& flag, const std::string& value) {
  std::error_code ec;
  if (value != camera::kPaperCameraName && !std::filesystem::is_regular_file(value, ec)) {
    throw UsageError(flag + " '" + value + "': neither 'paper' nor an existing camera_info YAML file");
  }
  return camera::resolve_camera(value);  // qrl::Error for a file that is no valid camera_info
}

}  // namespace qrl::cli

int main(int argc, char** argv) {
  if (argc == 2 && std::string_view(argv[1]) == "__zxing_worker") return qrl::evaldetect::zxing_worker_main();
  // Images are untrusted: OpenCV refuses a header announcing more pixels than this before allocating
  // (its default, 2^30, lets a 30000 x 30000 header allocate 900 MB). 10^8 = a 100-megapixel photo.
  ::setenv("OPENCV_IO_MAX_IMAGE_PIXELS", "100000000", /*overwrite=*/0);
  // Frame after frame (locate on a video or a folder, the evaluations): a frame's freed memory kept
  // for the next, not returned and faulted in again (qrl::keep_heap_for_frames).
  qrl::keep_heap_for_frames();
  CLI::App app{"qrlandmark: QR-code artificial landmarks for indoor service robots"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "qrlandmark 0.1.0");
  app.footer(
      "Each command: qrlandmark COMMAND [SUBCOMMAND] --help. Examples of every command: docs/cli.md.\n"
      "Exit codes: 0 success, 1 runtime failure, 2 usage error.");
  auto& reg = qrl::cli::registry();
  std::stable_sort(reg.begin(), reg.end(), [](auto& a, auto& b) { return a.first < b.first; });
  for (auto& [order, setup] : reg) setup(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::cerr << "qrlandmark: usage error: " << e.what() << "\n(run with --help for usage)\n";
    return 2;
  } catch (const qrl::UsageError& e) {
    std::cerr << "qrlandmark: usage error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "qrlandmark: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
