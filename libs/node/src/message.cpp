#include <argraph/node/message.h>

#include <cstdlib>
#include <new>

namespace argraph::node {

std::uint8_t* SlotAllocator::allocate(std::size_t size) {
  if (!slot_in_use_ && size <= slot_.size()) {
    slot_in_use_ = true;
    return slot_begin();
  }
  // Outgrown: the heap keeps the builder working; publishing reports kTooLarge.
  return new std::uint8_t[size];
}

void SlotAllocator::deallocate(std::uint8_t* p, std::size_t /*size*/) {
  if (p == slot_begin()) {
    slot_in_use_ = false;
    return;
  }
  delete[] p;
}

bool SlotAllocator::in_slot(const std::uint8_t* p, std::size_t size) const {
  const std::uint8_t* b = slot_begin();
  return p >= b && size <= slot_.size() && p + size <= b + slot_.size();
}

MessageLoan::State::State(bus::Loan l)
    : loan(std::move(l)),
      allocator(loan.buffer()),
      // The first allocation asks for initial_size rounded up to the alignment: ask for the
      // slot size rounded down so that it fits.
      builder(std::max<std::size_t>(loan.buffer().size() & ~std::size_t(7), 8), &allocator,
              false) {}

MessageLoan::MessageLoan(bus::Loan loan) : state_(std::make_unique<State>(std::move(loan))) {}

MessageLoan::~MessageLoan() = default;

}  // namespace argraph::node
