#include "dds/cdr_passthrough_type.h"

#include <fastdds/rtps/common/SerializedPayload.h>

#include <cstring>

namespace earmag::dds {

using eprosima::fastrtps::rtps::InstanceHandle_t;
using eprosima::fastrtps::rtps::SerializedPayload_t;

CdrPassthroughType::CdrPassthroughType(
    std::unique_ptr<eprosima::fastdds::dds::TopicDataType> generated)
    : generated_(std::move(generated)) {
  setName(generated_->getName());
  m_typeSize = generated_->m_typeSize;
  m_isGetKeyDefined = generated_->m_isGetKeyDefined;
  // No type objects in discovery (see idl/CMakeLists.txt): matching is by
  // type name, which the IDL version pins.
  auto_fill_type_object(false);
  auto_fill_type_information(false);
}

CdrPassthroughType::~CdrPassthroughType() {
  if (key_object_ != nullptr) generated_->deleteData(key_object_);
}

bool CdrPassthroughType::serialize(void* data, SerializedPayload_t* payload) {
  const auto* sample = static_cast<const CdrSample*>(data);
  if (sample->bytes.size() < 4 || sample->bytes.size() > payload->max_size) return false;
  std::memcpy(payload->data, sample->bytes.data(), sample->bytes.size());
  payload->length = static_cast<uint32_t>(sample->bytes.size());
  // Encapsulation id 0x0001 is little-endian CDR, 0x0000 big-endian.
  payload->encapsulation = sample->bytes[1] == 1 ? CDR_LE : CDR_BE;
  return true;
}

bool CdrPassthroughType::deserialize(SerializedPayload_t* payload, void* data) {
  auto* sample = static_cast<CdrSample*>(data);
  sample->bytes.assign(payload->data, payload->data + payload->length);
  return true;
}

std::function<uint32_t()> CdrPassthroughType::getSerializedSizeProvider(void* data) {
  const auto size = static_cast<uint32_t>(static_cast<CdrSample*>(data)->bytes.size());
  return [size] { return size; };
}

void* CdrPassthroughType::createData() { return new CdrSample(); }

void CdrPassthroughType::deleteData(void* data) { delete static_cast<CdrSample*>(data); }

bool CdrPassthroughType::getKey(void* data, InstanceHandle_t* handle, bool force_md5) {
  if (!m_isGetKeyDefined) return false;
  const auto* sample = static_cast<const CdrSample*>(data);
  // Every keyed write and many receptions come here (a sixth of a loaded
  // host's writes' cost was a payload allocated, copied and freed, and a
  // message created and destroyed, per call): the payload borrows the
  // sample's bytes, and one decoded message per type is reused.
  struct Borrowed {
    SerializedPayload_t payload;
    ~Borrowed() { payload.data = nullptr; }  // not ours to free
  } b;
  b.payload.data = const_cast<uint8_t*>(sample->bytes.data());  // only read
  b.payload.length = static_cast<uint32_t>(sample->bytes.size());
  b.payload.max_size = b.payload.length;
  b.payload.encapsulation = sample->bytes.size() > 1 && sample->bytes[1] == 1 ? CDR_LE : CDR_BE;
  std::lock_guard<std::mutex> lock(key_mutex_);
  if (key_object_ == nullptr) key_object_ = generated_->createData();
  try {
    return generated_->deserialize(&b.payload, key_object_) && generated_->getKey(key_object_, handle, force_md5);
  } catch (...) {
    return false;  // malformed bytes: no key, the write is refused
  }
}

}  // namespace earmag::dds
