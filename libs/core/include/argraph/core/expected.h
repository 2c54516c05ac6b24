#pragma once
// argraph::Expected<T, E>: a value or an error, for fallible operations across library APIs
// (C++20 has no std::expected). Library code never throws across its API; it returns
// Result<T, Code> = Expected<T, Failure<Code>> with an enum class Code and a message that
// names the input and what was expected.
//
// Thread-safety: like any value type. Accessing value() of an error (or error() of a value)
// is a bug and aborts.

#include <cstdio>
#include <cstdlib>
#include <string>
#include <type_traits>
#include <utility>
#include <variant>

namespace argraph {

/// An error code plus a human-readable message.
template <class Code>
struct Failure {
  Code code;
  std::string message;
};

template <class E>
struct Unexpected {
  E error;
};

template <class E>
Unexpected<std::decay_t<E>> unexpected(E&& e) {
  return {std::forward<E>(e)};
}

/// Builds the error side of a Result: `return fail(Error::kNotFound, "no topic " + name);`
template <class Code>
Unexpected<Failure<Code>> fail(Code code, std::string message) {
  return {Failure<Code>{code, std::move(message)}};
}

namespace detail {
[[noreturn]] inline void bad_expected_access(const char* what) {
  std::fprintf(stderr, "argraph::Expected: %s\n", what);
  std::abort();
}
}  // namespace detail

template <class T, class E>
class [[nodiscard]] Expected {
 public:
  Expected(const T& v) : v_(std::in_place_index<0>, v) {}
  Expected(T&& v) : v_(std::in_place_index<0>, std::move(v)) {}
  template <class U, class = std::enable_if_t<std::is_constructible_v<T, U&&> &&
                                              !std::is_same_v<std::decay_t<U>, Expected>>>
  Expected(U&& u) : v_(std::in_place_index<0>, T(std::forward<U>(u))) {}
  template <class G>
  Expected(Unexpected<G> e) : v_(std::in_place_index<1>, E(std::move(e.error))) {}

  bool has_value() const { return v_.index() == 0; }
  explicit operator bool() const { return has_value(); }

  T& value() & { check(); return std::get<0>(v_); }
  const T& value() const& { check(); return std::get<0>(v_); }
  T&& value() && { check(); return std::get<0>(std::move(v_)); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }

  const E& error() const {
    if (has_value()) detail::bad_expected_access("error() on a value");
    return std::get<1>(v_);
  }

 private:
  void check() const {
    if (!has_value()) detail::bad_expected_access("value() on an error");
  }
  std::variant<T, E> v_;
};

/// Expected<void, E>: success or an error.
template <class E>
class [[nodiscard]] Expected<void, E> {
 public:
  Expected() = default;
  template <class G>
  Expected(Unexpected<G> e) : e_(E(std::move(e.error))), ok_(false) {}
  bool has_value() const { return ok_; }
  explicit operator bool() const { return ok_; }
  void value() const {
    if (!ok_) detail::bad_expected_access("value() on an error");
  }
  const E& error() const {
    if (ok_) detail::bad_expected_access("error() on a value");
    return e_;
  }

 private:
  E e_{};
  bool ok_ = true;
};

/// The usual result type of argraph libraries.
template <class T, class Code>
using Result = Expected<T, Failure<Code>>;

}  // namespace argraph
