// Result<T> and Status: how earmag reports recoverable errors at its boundaries.
//
// Configuration files, plugin libraries, recordings and network input are all
// things a user can get wrong; those failures come back as values carrying a
// message meant for a person ("gateway.yaml:12: unknown key 'domian_id'"), never
// as exceptions or aborts. Programmer errors (calling value() on an error) are
// checked with assert-like aborts instead, because they are bugs, not input.
//
// Usage:
//   Result<Config> r = load_config(path);
//   if (!r) { std::cerr << r.error().message << "\n"; return 3; }
//   use(*r);
#pragma once

#include <cstdio>
#include <cstdlib>
#include <string>
#include <utility>
#include <variant>

namespace earmag {

// A failure meant for a person: one line, naming the thing that was wrong.
struct Error {
  std::string message;
};

inline Error make_error(std::string message) { return Error{std::move(message)}; }

template <typename T>
class [[nodiscard]] Result {
 public:
  Result(T value) : v_(std::move(value)) {}       // NOLINT: implicit by design
  Result(Error error) : v_(std::move(error)) {}   // NOLINT: implicit by design

  bool ok() const { return v_.index() == 0; }
  explicit operator bool() const { return ok(); }

  T& value() & { check_ok(); return std::get<0>(v_); }
  const T& value() const& { check_ok(); return std::get<0>(v_); }
  T&& value() && { check_ok(); return std::get<0>(std::move(v_)); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  T&& operator*() && { return std::move(*this).value(); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }

  const Error& error() const {
    if (ok()) die("Result::error() called on a value");
    return std::get<1>(v_);
  }

 private:
  void check_ok() const {
    if (!ok()) die(("Result::value() called on error: " + std::get<1>(v_).message).c_str());
  }
  [[noreturn]] static void die(const char* what) {
    std::fprintf(stderr, "earmag: programming error: %s\n", what);
    std::abort();
  }
  std::variant<T, Error> v_;
};

// Success or an Error, for operations that return nothing.
class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(Error error) : error_(std::move(error)), ok_(false) {}  // NOLINT: implicit by design
  static Status Ok() { return Status(); }

  bool ok() const { return ok_; }
  explicit operator bool() const { return ok_; }
  const Error& error() const { return error_; }
  const std::string& message() const { return error_.message; }

 private:
  Error error_;
  bool ok_ = true;
};

}  // namespace earmag
