#pragma once
// Little-endian writing into a growing buffer and bounds-checked reading of a byte span, with
// error messages that name the record, the field and the byte offset in the file.
#include <cstdint>
#include <cstring>
#include <span>
#include <string>
#include <vector>

#include <argraph/bag/mcap.h>

namespace argraph::bag::mcap {

class ByteWriter {
 public:
  explicit ByteWriter(std::vector<std::uint8_t>* out) : out_(out) {}
  std::size_t size() const { return out_->size(); }
  void u8(std::uint8_t v) { out_->push_back(v); }
  void u16(std::uint16_t v) { put(v); }
  void u32(std::uint32_t v) { put(v); }
  void u64(std::uint64_t v) { put(v); }
  void raw(std::span<const std::uint8_t> b) { out_->insert(out_->end(), b.begin(), b.end()); }
  void str(std::string_view s) {
    u32(std::uint32_t(s.size()));
    out_->insert(out_->end(), s.begin(), s.end());
  }
  std::size_t reserve_u32() {
    const std::size_t at = out_->size();
    u32(0);
    return at;
  }
  void patch_u32_length(std::size_t at) {
    const std::uint32_t n = std::uint32_t(out_->size() - at - 4);
    std::memcpy(out_->data() + at, &n, 4);
  }
  void patch_u64(std::size_t at, std::uint64_t v) { std::memcpy(out_->data() + at, &v, 8); }
  std::span<const std::uint8_t> view_from(std::size_t start) const {
    return {out_->data() + start, out_->size() - start};
  }

 private:
  template <class T>
  void put(T v) {
    std::uint8_t b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));  // little-endian host (x86-64, aarch64)
    out_->insert(out_->end(), b, b + sizeof(T));
  }
  std::vector<std::uint8_t>* out_;
};

class ByteReader {
 public:
  ByteReader(std::span<const std::uint8_t> data, std::uint64_t base_offset, std::string record,
             std::uint64_t record_offset)
      : data_(data), base_(base_offset), record_(std::move(record)), record_offset_(record_offset) {}

  bool empty() const { return pos_ >= data_.size(); }
  std::size_t remaining() const { return data_.size() - pos_; }
  std::size_t position() const { return pos_; }
  std::span<const std::uint8_t> span(std::size_t start, std::size_t n) const {
    return data_.subspan(start, n);
  }
  std::string where() const {
    return " in " + record_ + " record at byte " + std::to_string(record_offset_);
  }

  template <class T>
  BagResult<T> uint(const char* field) {
    if (remaining() < sizeof(T)) return short_read(field, sizeof(T));
    T v;
    std::memcpy(&v, data_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  BagResult<std::uint8_t> u8(const char* f) { return uint<std::uint8_t>(f); }
  BagResult<std::uint16_t> u16(const char* f) { return uint<std::uint16_t>(f); }
  BagResult<std::uint32_t> u32(const char* f) { return uint<std::uint32_t>(f); }
  BagResult<std::uint64_t> u64(const char* f) { return uint<std::uint64_t>(f); }

  BagResult<std::string> str(const char* field) {
    auto n = u32(field);
    if (!n) return unexpected(n.error());
    if (remaining() < *n) return short_read(field, *n);
    std::string s(reinterpret_cast<const char*>(data_.data() + pos_), *n);
    pos_ += *n;
    return s;
  }
  BagResult<Bytes> bytes(std::uint64_t n, const char* field) {
    if (remaining() < n) return short_read(field, n);
    Bytes b(data_.begin() + pos_, data_.begin() + pos_ + n);
    pos_ += n;
    return b;
  }
  BagResult<ByteReader> sub(std::uint64_t n, const char* field) {
    if (remaining() < n) return short_read(field, n);
    ByteReader r(data_.subspan(pos_, n), base_ + pos_, record_, record_offset_);
    pos_ += n;
    return r;
  }

 private:
  Unexpected<Failure<Error>> short_read(const char* field, std::uint64_t need) const {
    return fail(Error::kCorrupt, "field " + std::string(field) + " at byte " +
                                     std::to_string(base_ + pos_) + " needs " +
                                     std::to_string(need) + " bytes but the record has " +
                                     std::to_string(remaining()) + " left" + where());
  }
  std::span<const std::uint8_t> data_;
  std::uint64_t base_;
  std::string record_;
  std::uint64_t record_offset_;
  std::size_t pos_ = 0;
};

}  // namespace argraph::bag::mcap
