// The emulated slaves frame by frame, with hand-built datagrams and known answers (ETG.1000
// register map): addressing and working counter per command, the SII interface, the AL state
// machine's refusals, a CoE SDO upload through the mailbox, FMMU process data.
#include <catch2/catch.hpp>

#include <cstring>
#include <vector>

#include "plant.h"
#include "reflex/ethercat/pdo.h"
#include "slaves.h"

using namespace reflex::ethercat;
using namespace reflex::ethercat::emu;

namespace {
struct Line {
  FirstOrderPlant plant;
  PlantInput in;
  Bus bus;
  Line() {
    DriveScaling sc;
    sc.rated_current_A = 3.0;
    for (int p = 1; p <= 3; ++p)
      bus.slaves.push_back(std::make_unique<EmuDrive>(p, false, Identity{0x6A, 0x03000600}, sc, p - 1, &plant, &in));
    bus.slaves.push_back(std::make_unique<EmuImu>(4, true, Identity{1946, 0x1234ABCD}, &plant));
  }
  // One datagram in one frame; returns (data, wkc) and the ADP as it came back.
  struct Reply { std::vector<std::uint8_t> data; int wkc; std::uint16_t adp; };
  Reply run(std::uint8_t cmd, std::uint16_t adp, std::uint16_t ado, std::vector<std::uint8_t> data) {
    std::vector<std::uint8_t> f(16 + 10 + data.size() + 2, 0);
    f[12] = 0x88; f[13] = 0xA4;
    put_u16(&f[14], static_cast<std::uint16_t>((10 + data.size() + 2) | 0x1000));
    f[16] = cmd;
    f[17] = 0x42;
    put_u16(&f[18], adp);
    put_u16(&f[20], ado);
    put_u16(&f[22], static_cast<std::uint16_t>(data.size()));
    std::memcpy(&f[26], data.data(), data.size());
    REQUIRE(bus.process(f.data(), static_cast<int>(f.size()), 1e-3));
    Reply r;
    r.data.assign(f.begin() + 26, f.begin() + 26 + data.size());
    r.wkc = get_u16(&f[26 + data.size()]);
    r.adp = get_u16(&f[18]);
    return r;
  }
  std::uint16_t u16(const Reply& r, int at = 0) { return get_u16(r.data.data() + at); }
};
std::vector<std::uint8_t> w16(std::uint16_t v) { return {static_cast<std::uint8_t>(v), static_cast<std::uint8_t>(v >> 8)}; }
}  // namespace

TEST_CASE("emulator: broadcast read counts every slave; auto-increment addresses one; FPRD the configured one") {
  Line l;
  auto r = l.run(7, 0, 0x0000, {0, 0});  // BRD type register
  CHECK(r.wkc == 4);
  CHECK(l.u16(r) == 0x0111);  // type 0x11 | revision 0x01 << 8, ORed over the line
  CHECK(r.adp == 4);
  // APWR at position 2 (ADP = 1 - 2) sets its station address 0x1002.
  r = l.run(2, static_cast<std::uint16_t>(1 - 2), 0x0010, w16(0x1002));
  CHECK(r.wkc == 1);
  r = l.run(4, 0x1002, 0x0010, {0, 0});
  CHECK(r.wkc == 1);
  CHECK(l.u16(r) == 0x1002);
  CHECK(l.run(4, 0x1005, 0x0010, {0, 0}).wkc == 0);  // nobody has 0x1005
  // DL status: port 1 open with communication except on the last slave.
  CHECK((l.u16(l.run(1, 0, 0x0110, {0, 0})) & 0x0C00) == 0x0800);
  CHECK((l.u16(l.run(1, static_cast<std::uint16_t>(1 - 4), 0x0110, {0, 0})) & 0x0C00) == 0x0400);
}

TEST_CASE("emulator: SII reads give the identity, 8 bytes at a time") {
  Line l;
  l.run(2, 0, 0x0010, w16(0x1001));
  l.run(2, static_cast<std::uint16_t>(-3), 0x0010, w16(0x1004));
  for (auto [station, vendor, product] : {std::tuple{0x1001, 0x6Au, 0x03000600u}, std::tuple{0x1004, 1946u, 0x1234ABCDu}}) {
    auto r = l.run(4, static_cast<std::uint16_t>(station), 0x0502, {0, 0});
    CHECK((l.u16(r) & 0x0040) != 0);  // 8-byte reads
    CHECK((l.u16(r) & 0x8000) == 0);  // not busy
    l.run(5, static_cast<std::uint16_t>(station), 0x0502, {0x00, 0x01, 0x08, 0x00, 0x00, 0x00});  // read word 8
    r = l.run(4, static_cast<std::uint16_t>(station), 0x0508, std::vector<std::uint8_t>(8, 0));
    CHECK(get_u32(r.data.data()) == vendor);
    CHECK(get_u32(r.data.data() + 4) == product);
  }
}

TEST_CASE("emulator: AL state machine refuses INIT -> SAFE-OP and a mailbox slave without mailbox") {
  Line l;
  l.run(2, 0, 0x0010, w16(0x1001));
  l.run(5, 0x1001, 0x0120, w16(0x0004));  // SAFE-OP from INIT
  auto r = l.run(4, 0x1001, 0x0130, std::vector<std::uint8_t>(6, 0));
  CHECK(l.u16(r, 0) == 0x0011);  // INIT + error
  CHECK(l.u16(r, 4) == 0x0011);  // invalid requested state change
  l.run(5, 0x1001, 0x0120, w16(0x0012));  // PRE-OP + ack, but no mailbox sync managers set
  r = l.run(4, 0x1001, 0x0130, std::vector<std::uint8_t>(6, 0));
  CHECK(l.u16(r, 0) == 0x0011);
  CHECK(l.u16(r, 4) == 0x0016);  // invalid mailbox configuration
}

TEST_CASE("emulator: CoE SDO upload of 0x1018:02 through the mailbox; PDO assignment only in PRE-OP") {
  Line l;
  l.run(2, 0, 0x0010, w16(0x1001));
  const std::vector<std::uint8_t> sms = {0x00, 0x10, 128, 0, 0x26, 0, 1, 0, 0x80, 0x10, 128, 0, 0x22, 0, 1, 0};
  CHECK(l.run(5, 0x1001, 0x0800, sms).wkc == 1);
  l.run(5, 0x1001, 0x0120, w16(0x0012));
  CHECK(l.u16(l.run(4, 0x1001, 0x0130, {0, 0})) == 0x0002);  // PRE-OP
  auto sdo = [&](std::vector<std::uint8_t> body) {
    std::vector<std::uint8_t> mbx(128, 0);
    put_u16(&mbx[0], 10);
    mbx[5] = 0x03 | 0x10;  // CoE, counter 1
    put_u16(&mbx[6], 2u << 12);  // SDO request
    std::memcpy(&mbx[8], body.data(), body.size());
    CHECK(l.run(5, 0x1001, 0x1000, mbx).wkc == 1);
    CHECK((l.run(4, 0x1001, 0x080D, {0})).data[0] & 0x08);  // input mailbox full
    auto r = l.run(4, 0x1001, 0x1080, std::vector<std::uint8_t>(128, 0));
    CHECK((l.run(4, 0x1001, 0x080D, {0})).data[0] == 0);  // read empties it
    CHECK((r.data[5] & 0x0F) == 0x03);
    CHECK((get_u16(&r.data[6]) >> 12) == 3);  // SDO response
    return r.data;
  };
  auto r = sdo({0x40, 0x18, 0x10, 0x02, 0, 0, 0, 0});  // upload 0x1018:02
  CHECK(r[8] == 0x43);                                  // expedited, 4 bytes
  CHECK(get_u32(&r[12]) == 0x03000600u);
  r = sdo({0x40, 0x12, 0x1C, 0x01, 0, 0, 0, 0});        // 0x1C12:01, the default assignment
  CHECK(r[8] == 0x4B);                                  // 2 bytes
  CHECK(get_u16(&r[12]) == 0x1702);
  r = sdo({0x2B, 0x12, 0x1C, 0x01, 0x03, 0x17, 0, 0});  // download 0x1C12:01 = 0x1703
  CHECK(r[8] == 0x60);
  r = sdo({0x2B, 0x12, 0x1C, 0x01, 0x99, 0x17, 0, 0});  // a PDO the drive does not have
  CHECK(r[8] == 0x80);
  CHECK(get_u32(&r[12]) == 0x06090030u);
  r = sdo({0x40, 0x34, 0x12, 0x00, 0, 0, 0, 0});        // no such object
  CHECK(r[8] == 0x80);
  CHECK(get_u32(&r[12]) == 0x06020000u);
}

TEST_CASE("emulator: FMMU process data and the working counter by state") {
  Line l;
  // The IMU alone (position 4): SM1 at 0x1200, FMMU0 reads 28 bytes at logical 0x100.
  l.run(2, static_cast<std::uint16_t>(-3), 0x0010, w16(0x1004));
  l.run(5, 0x1004, 0x0808, {0x00, 0x12, 28, 0, 0x20, 0, 1, 0});
  std::vector<std::uint8_t> fmmu(16, 0);
  put_u32(&fmmu[0], 0x100);
  put_u16(&fmmu[4], 28);
  fmmu[7] = 7;
  put_u16(&fmmu[8], 0x1200);
  fmmu[11] = 1;  // read
  fmmu[12] = 1;  // active
  l.run(5, 0x1004, 0x0600, fmmu);
  auto lrd = [&]() { return l.run(10, 0x0100, 0x0000, std::vector<std::uint8_t>(28, 0)); };
  CHECK(lrd().wkc == 0);  // INIT: no inputs
  l.run(5, 0x1004, 0x0120, w16(0x0002));
  l.run(5, 0x1004, 0x0120, w16(0x0004));
  CHECK(l.u16(l.run(4, 0x1004, 0x0130, {0, 0})) == 0x0004);
  auto r1 = lrd();
  auto r2 = lrd();
  l.plant.step(1e-3, l.in);  // the sensor delivers one sample
  auto r3 = lrd();
  CHECK(r1.wkc == 1);
  CHECK(get_f32(&r1.data[8]) == Approx(9.81f));          // acc z at rest
  // The counter counts the sensor's samples, not the frames: unchanged without a new one.
  CHECK(get_u32(&r2.data[24]) == get_u32(&r1.data[24]));
  CHECK(get_u32(&r3.data[24]) == get_u32(&r1.data[24]) + 1);
  CHECK(l.run(10, 0x0200, 0x0000, std::vector<std::uint8_t>(4, 0)).wkc == 0);  // outside its range
}
