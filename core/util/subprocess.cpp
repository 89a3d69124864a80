#include "util/subprocess.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <string>
#include <sstream>
#include <cstdlib>
#include <thread>

namespace earmag {

Result<std::string> find_on_path(const std::string& program) {
  if (program.find('/') != std::string::npos) {
    if (access(program.c_str(), X_OK) == 0) return program;
    return make_error(program + ": not found or not executable");
  }
  const char* path = std::getenv("PATH");
  std::stringstream dirs(path != nullptr ? path : "/usr/local/bin:/usr/bin:/bin");
  for (std::string dir; std::getline(dirs, dir, ':');) {
    if (dir.empty()) continue;
    const std::string candidate = dir + "/" + program;
    if (access(candidate.c_str(), X_OK) == 0) return candidate;
  }
  return make_error(program + ": not found on PATH");
}

std::string self_executable() {
  std::error_code ec;
  const auto p = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::string() : p.string();
}

Result<Subprocess> Subprocess::start(const Options& options) {
  if (options.argv.empty()) return make_error("subprocess: empty argv");
  std::vector<char*> argv;
  for (const auto& a : options.argv) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  // A pipe closed on exec tells the parent whether exec worked.
  int fds[2];
  if (pipe2(fds, O_CLOEXEC) != 0) return make_error(std::string("pipe: ") + std::strerror(errno));
  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid < 0) return make_error(std::string("fork: ") + std::strerror(errno));
  if (pid == 0) {
    close(fds[0]);
    sigset_t all;
    sigemptyset(&all);
    pthread_sigmask(SIG_SETMASK, &all, nullptr);  // the child starts with a clean mask
    // A child never outlives its parent: a crashed test or demo must not leave
    // a host running on the domain.
    // (PDEATHSIG follows the thread that forked: start children from a thread
    // that lives as long as they should.)
    prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (getppid() != parent) _exit(127);  // the parent died before prctl took effect
    auto redirect = [](const std::string& file, int fd) {
      if (file.empty()) return;
      const int out = open(file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      if (out >= 0) {
        dup2(out, fd);
        close(out);
      }
    };
    redirect(options.stdout_file, STDOUT_FILENO);
    redirect(options.stderr_file, STDERR_FILENO);
    // The parent's sockets (DDS) and files are not the child's business; the
    // exec-status pipe is close-on-exec and stays open until exec.
    for (int fd = 3; fd < 1024; ++fd)
      if (fd != fds[1]) close(fd);
    execv(argv[0], argv.data());
    const int err = errno;
    (void)!write(fds[1], &err, sizeof(err));
    _exit(127);
  }
  close(fds[1]);
  int child_errno = 0;
  const ssize_t n = read(fds[0], &child_errno, sizeof(child_errno));
  close(fds[0]);
  if (n == static_cast<ssize_t>(sizeof(child_errno))) {
    waitpid(pid, nullptr, 0);
    return make_error("cannot execute " + options.argv[0] + ": " + std::strerror(child_errno));
  }
  return Subprocess(pid);
}

Subprocess::Subprocess(Subprocess&& o) noexcept : pid_(o.pid_), reaped_(o.reaped_), status_(o.status_) {
  o.pid_ = -1;
}

Subprocess& Subprocess::operator=(Subprocess&& o) noexcept {
  if (this != &o) {
    if (pid_ > 0 && !reaped_) terminate();
    pid_ = o.pid_;
    reaped_ = o.reaped_;
    status_ = o.status_;
    o.pid_ = -1;
  }
  return *this;
}

Subprocess::~Subprocess() {
  if (pid_ > 0 && !reaped_) terminate();
}

bool Subprocess::running() {
  if (pid_ <= 0 || reaped_) return false;
  int st = 0;
  const pid_t r = waitpid(pid_, &st, WNOHANG);
  if (r == pid_) {
    reaped_ = true;
    status_ = st;
    return false;
  }
  if (r < 0 && errno == ECHILD) {
    // Reaped elsewhere: the PID may already belong to someone else; never signal it again.
    reaped_ = true;
    status_ = -1;
    return false;
  }
  return true;
}

void Subprocess::signal(int sig) {
  if (pid_ > 0 && !reaped_) kill(pid_, sig);
}

int Subprocess::wait(double timeout_s) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (running()) {
    if (std::chrono::steady_clock::now() >= deadline) return -1;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  if (pid_ <= 0 || status_ == -1) return -1;
  if (WIFEXITED(status_)) return WEXITSTATUS(status_);
  if (WIFSIGNALED(status_)) return 128 + WTERMSIG(status_);
  return -1;
}

int Subprocess::terminate(double grace_s) {
  signal(SIGTERM);
  int rc = wait(grace_s);
  if (rc == -1 && running()) {
    signal(SIGKILL);
    rc = wait(5.0);
  }
  return rc;
}

}  // namespace earmag
