#pragma once
// Building FlatBuffers in place, inside a loaned bus slot (zero copy).
//
// SlotAllocator hands the slot's memory to a flatbuffers::FlatBufferBuilder: the builder
// writes back to front, so the finished message is the tail [offset, offset + size) of the
// region it was given, and Publisher::publish(loan, offset, size, stamp) publishes exactly
// that. If a message outgrows the slot the allocator falls back to the heap so the builder
// never sees a null pointer; publishing such a message then fails with Error::kTooLarge.
//
// Ownership: a MessageLoan owns its bus::Loan (the slot), allocator and builder; destroying
// it unpublished returns the slot. Not thread-safe; movable, not copyable.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>

#include <flatbuffers/flatbuffers.h>

#include <argraph/bus/bus.h>

namespace argraph::node {

/// A flatbuffers::Allocator whose first allocation (up to the slot size) is the slot.
class SlotAllocator final : public flatbuffers::Allocator {
 public:
  explicit SlotAllocator(std::span<std::byte> slot) : slot_(slot) {}
  std::uint8_t* allocate(std::size_t size) override;
  void deallocate(std::uint8_t* p, std::size_t size) override;
  /// True when [p, p + size) lies inside the slot.
  bool in_slot(const std::uint8_t* p, std::size_t size) const;
  std::uint8_t* slot_begin() const { return reinterpret_cast<std::uint8_t*>(slot_.data()); }
  std::size_t slot_bytes() const { return slot_.size(); }

 private:
  std::span<std::byte> slot_;
  bool slot_in_use_ = false;
};

/// A loaned slot with a FlatBufferBuilder that builds into it.
class MessageLoan {
 public:
  MessageLoan() = default;
  explicit MessageLoan(bus::Loan loan);
  MessageLoan(MessageLoan&&) noexcept = default;
  MessageLoan& operator=(MessageLoan&&) noexcept = default;
  ~MessageLoan();

  /// The builder; build the message and pass its root offset to publish().
  flatbuffers::FlatBufferBuilder& builder() { return state_->builder; }
  bool valid() const { return state_ != nullptr; }

  struct State {
    explicit State(bus::Loan l);
    bus::Loan loan;
    SlotAllocator allocator;
    flatbuffers::FlatBufferBuilder builder;
  };
  /// For publishers: releases the state (the loan) to publish it.
  std::unique_ptr<State> release() { return std::move(state_); }

 private:
  std::unique_ptr<State> state_;
};

}  // namespace argraph::node
