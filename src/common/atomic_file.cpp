#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <random>
#include <sstream>

#include "qrlandmark/common.hpp"

namespace qrl {
namespace fs = std::filesystem;

namespace {

fs::path temp_sibling(const fs::path& path) {
  static thread_local std::mt19937_64 rng{std::random_device{}()};
  std::ostringstream name;
  name << "." << path.filename().string() << ".tmp." << ::getpid() << "." << std::hex << rng();
  return path.parent_path() / name.str();
}

void fsync_path(const fs::path& p) {
  int fd = ::open(p.c_str(), O_RDONLY);
  if (fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
}

// Creates `tmp` (which must not exist) holding `bytes`. Throws qrl::Error with strerror.
void write_new_file(const fs::path& tmp, std::string_view bytes) {
  int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) throw Error(std::strerror(errno));
  size_t done = 0;
  while (done < bytes.size()) {
    ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      int err = errno;
      ::close(fd);
      throw Error(std::strerror(err));
    }
    done += static_cast<size_t>(n);
  }
  if (::close(fd) != 0) throw Error(std::strerror(errno));
}

}  // namespace

void write_file_atomic_with(const fs::path& path, const std::function<void(const fs::path&)>& write) {
  if (path.empty()) throw Error("output path is empty");
  const fs::path dir = path.parent_path().empty() ? fs::path(".") : path.parent_path();
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    throw Error("cannot write '" + path.string() + "': folder '" + dir.string() + "' does not exist");
  }
  const fs::path tmp = temp_sibling(path);
  try {
    write(tmp);
    if (!fs::exists(tmp, ec)) throw Error("writer produced no file");
    fsync_path(tmp);
    fs::rename(tmp, path);  // atomic on POSIX within one file system
  } catch (const std::exception& e) {
    fs::remove(tmp, ec);
    throw Error("cannot write '" + path.string() + "': " + e.what());
  }
  fsync_path(dir);
}

void write_file_atomic(const fs::path& path, std::string_view bytes) {
  write_file_atomic_with(path, [&](const fs::path& tmp) { write_new_file(tmp, bytes); });
}

void write_files_atomic(const std::vector<std::pair<fs::path, std::string>>& files) {
  std::vector<fs::path> temps;
  std::error_code ec;
  const auto remove_temps = [&] {
    for (const fs::path& t : temps) fs::remove(t, ec);
  };
  // Phase 1: every new file beside its target; nothing visible changes yet.
  for (const auto& [path, bytes] : files) {
    if (path.empty()) {
      remove_temps();
      throw Error("output path is empty");
    }
    const fs::path dir = path.parent_path().empty() ? fs::path(".") : path.parent_path();
    if (!fs::is_directory(dir, ec)) {
      remove_temps();
      throw Error("cannot write '" + path.string() + "': folder '" + dir.string() + "' does not exist");
    }
    temps.push_back(temp_sibling(path));
    try {
      write_new_file(temps.back(), bytes);
      fsync_path(temps.back());
    } catch (const std::exception& e) {
      remove_temps();
      throw Error("cannot write '" + path.string() + "': " + e.what());
    }
  }
  // Phase 2: the renames, in order.
  for (std::size_t i = 0; i < files.size(); ++i) {
    fs::rename(temps[i], files[i].first, ec);
    if (ec) {
      const std::string why = ec.message();
      for (std::size_t j = i; j < temps.size(); ++j) fs::remove(temps[j], ec);
      throw Error("cannot write '" + files[i].first.string() + "': " + why);
    }
  }
  for (const auto& [path, bytes] : files) fsync_path(path.parent_path().empty() ? fs::path(".") : path.parent_path());
}

std::string read_file(const fs::path& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw Error("cannot read '" + path.string() + "': no such file");
  if (fs::is_directory(path, ec)) throw Error("cannot read '" + path.string() + "': is a folder");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot read '" + path.string() + "': " + std::strerror(errno));
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw Error("cannot read '" + path.string() + "': read error");
  return ss.str();
}

}  // namespace qrl
