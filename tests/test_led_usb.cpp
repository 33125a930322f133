// The LED controller's libusb (vendor-class, bulk) transport against the firmware logic behind
// an emulated usbdevfs device in a umockdev testbed: bulk transfers, a read timeout, and
// hotplug leave/arrive with the controller reconnecting. Run under umockdev-wrapper (CTest does).
#include <linux/usbdevice_fs.h>
#include <sys/ioctl.h>
#include <umockdev.h>

#include <QCoreApplication>
#include <QTest>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <mutex>
#include <thread>

#include "hardware/led/firmware.h"
#include "hardware/led/led_controller.h"
#include "hardware/led/usb_transport.h"
#include "tests/test_support.h"

using namespace skin;
using namespace skin::led;
using skin::test::errorOf;

namespace {

constexpr const char* kSysfs = "/sys/devices/pci0000:00/0000:00:14.0/usb1/1-3";
constexpr const char* kDevice = "/dev/bus/usb/001/009";

// The device side: OUT URBs feed the firmware's line handler, IN URBs take its replies and
// events. Every ioctl also advances the firmware's clock, so timed events flow out.
struct UsbFirmware {
  std::mutex mutex;
  LedFirmware firmware;
  std::string input, output;
  std::deque<UMockdevIoctlData*> pendingIn, done;
  std::chrono::steady_clock::time_point start = std::chrono::steady_clock::now();
  int outTransfers = 0;

  Micros now() const {
    return std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::steady_clock::now() -
                                                                 start)
        .count();
  }
  void emitLines(const std::vector<std::string>& lines) {
    for (const auto& l : lines) output += l + "\n";
  }
  void consume(const char* data, int n) {
    input.append(data, static_cast<std::size_t>(n));
    for (std::size_t lf; (lf = input.find('\n')) != std::string::npos;) {
      emitLines(firmware.handle(input.substr(0, lf), now()).lines());
      input.erase(0, lf + 1);
    }
  }
  void pump() {
    emitLines(firmware.advance(now()));
    while (!output.empty() && !pendingIn.empty()) {
      UMockdevIoctlData* urbData = pendingIn.front();
      pendingIn.pop_front();
      auto* urb = reinterpret_cast<usbdevfs_urb*>(urbData->data);
      UMockdevIoctlData* buffer = umockdev_ioctl_data_resolve(
          urbData, G_STRUCT_OFFSET(usbdevfs_urb, buffer), urb->buffer_length, nullptr);
      const int n = std::min(static_cast<int>(output.size()), urb->buffer_length);
      std::memcpy(buffer->data, output.data(), static_cast<std::size_t>(n));
      umockdev_ioctl_data_unref(buffer);
      output.erase(0, static_cast<std::size_t>(n));
      urb->actual_length = n;
      urb->status = 0;
      done.push_back(urbData);
    }
  }
};

gboolean onIoctl(UMockdevIoctlBase*, UMockdevIoctlClient* client, gpointer self) {
  auto& dev = *static_cast<UsbFirmware*>(self);
  const gulong request = umockdev_ioctl_client_get_request(client);
  UMockdevIoctlData* arg = umockdev_ioctl_client_get_arg(client);
  std::lock_guard lock(dev.mutex);
  switch (request) {
    case USBDEVFS_GET_CAPABILITIES: {
      UMockdevIoctlData* d = umockdev_ioctl_data_resolve(arg, 0, sizeof(guint32), nullptr);
      *reinterpret_cast<guint32*>(d->data) = USBDEVFS_CAP_BULK_CONTINUATION |
                                             USBDEVFS_CAP_NO_PACKET_SIZE_LIM |
                                             USBDEVFS_CAP_ZERO_PACKET;
      umockdev_ioctl_data_unref(d);
      umockdev_ioctl_client_complete(client, 0, 0);
      return TRUE;
    }
    case USBDEVFS_CLAIMINTERFACE:
    case USBDEVFS_RELEASEINTERFACE:
    case USBDEVFS_CLEAR_HALT:
    case USBDEVFS_RESET:
    case USBDEVFS_RESETEP:
    case USBDEVFS_SETINTERFACE:
    case USBDEVFS_DISCONNECT_CLAIM:
      umockdev_ioctl_client_complete(client, 0, 0);
      return TRUE;
    case USBDEVFS_SUBMITURB: {
      UMockdevIoctlData* urbData =
          umockdev_ioctl_data_resolve(arg, 0, sizeof(usbdevfs_urb), nullptr);
      auto* urb = reinterpret_cast<usbdevfs_urb*>(urbData->data);
      if (urb->endpoint == kBulkOut) {
        UMockdevIoctlData* buffer = umockdev_ioctl_data_resolve(
            urbData, G_STRUCT_OFFSET(usbdevfs_urb, buffer), urb->buffer_length, nullptr);
        dev.consume(reinterpret_cast<const char*>(buffer->data), urb->buffer_length);
        umockdev_ioctl_data_unref(buffer);
        ++dev.outTransfers;
        urb->actual_length = urb->buffer_length;
        urb->status = 0;
        dev.done.push_back(urbData);
      } else if (urb->endpoint == kBulkIn) {
        dev.pendingIn.push_back(urbData);
      } else {
        umockdev_ioctl_data_unref(urbData);
        umockdev_ioctl_client_complete(client, -1, EINVAL);
        return TRUE;
      }
      dev.pump();
      umockdev_ioctl_client_complete(client, 0, 0);
      return TRUE;
    }
    case USBDEVFS_REAPURB:
    case USBDEVFS_REAPURBNDELAY: {
      dev.pump();
      if (dev.done.empty()) {
        umockdev_ioctl_client_complete(client, -1, EAGAIN);
        return TRUE;
      }
      UMockdevIoctlData* urbData = dev.done.front();
      dev.done.pop_front();
      UMockdevIoctlData* slot = umockdev_ioctl_data_resolve(arg, 0, sizeof(gpointer), nullptr);
      umockdev_ioctl_data_set_ptr(slot, 0, urbData);
      umockdev_ioctl_data_unref(slot);
      umockdev_ioctl_data_unref(urbData);
      umockdev_ioctl_client_complete(client, 0, 0);
      return TRUE;
    }
    case USBDEVFS_DISCARDURB: {  // a timed-out IN transfer is cancelled
      const gulong address = reinterpret_cast<gulong>(*reinterpret_cast<void**>(arg->data));
      for (auto it = dev.pendingIn.begin(); it != dev.pendingIn.end(); ++it)
        if ((*it)->client_addr == address) {
          reinterpret_cast<usbdevfs_urb*>((*it)->data)->status = -ENOENT;
          dev.done.push_back(*it);
          dev.pendingIn.erase(it);
          umockdev_ioctl_client_complete(client, 0, 0);
          return TRUE;
        }
      umockdev_ioctl_client_complete(client, -1, EINVAL);
      return TRUE;
    }
    default:
      return FALSE;
  }
}

LedController::Options usbOptions(int timeoutMs, int retries) {
  LedController::Options o;
  o.timeoutMs = timeoutMs;
  o.retries = retries;
  o.backoffMs = 40;
  return o;
}

std::string deviceDescription() {
  gchar* text = nullptr;
  GError* error = nullptr;
  const std::string file = SKIN_SOURCE_DIR "/tests/data/ledsphere-vendor.umockdev";
  if (!g_file_get_contents(file.c_str(), &text, nullptr, &error)) {
    qWarning("%s: %s", file.c_str(), error->message);
    g_error_free(error);
    return {};
  }
  std::string out(text);
  g_free(text);
  return out;
}

}  // namespace

class TestLedUsb : public QObject {
  Q_OBJECT

  UMockdevTestbed* testbed_ = nullptr;
  UMockdevIoctlBase* handler_ = nullptr;
  UsbFirmware device_;

  bool plugIn() {
    GError* error = nullptr;
    const std::string description = deviceDescription();
    if (!umockdev_testbed_attach_ioctl(testbed_, kDevice, handler_, &error) ||
        !umockdev_testbed_add_from_string(testbed_, description.c_str(), &error)) {
      qWarning("umockdev: %s", error ? error->message : "?");
      return false;
    }
    umockdev_testbed_uevent(testbed_, kSysfs, "add");
    return true;
  }
  void unplug() {
    umockdev_testbed_uevent(testbed_, kSysfs, "remove");
    umockdev_testbed_remove_device(testbed_, kSysfs);
    umockdev_testbed_detach_ioctl(testbed_, kDevice, nullptr);
  }

 private slots:
  void initTestCase() {
    const char* preload = std::getenv("LD_PRELOAD");
    if (!preload || !std::strstr(preload, "umockdev-preload"))
      QSKIP("run under umockdev-wrapper (CTest does)");
    testbed_ = umockdev_testbed_new();
    handler_ = umockdev_ioctl_base_new();
    g_signal_connect(handler_, "handle-ioctl", G_CALLBACK(onIoctl), &device_);
    QVERIFY(plugIn());
  }

  void bulkTransfersCarryTheProtocol() {
    UsbTransport usb(kUsbVendorClassVendorId, kUsbVendorClassProductId);
    usb.open();
    usb.write("1 HELLO\n", 500);
    std::string reply;
    for (int i = 0; i < 10 && reply.find('\n') == std::string::npos; ++i) reply += usb.read(200);
    QVERIFY2(reply.rfind("1 OK LEDSPHERE proto=1", 0) == 0, reply.c_str());
    // Nothing pending: the read times out (the IN URB is discarded) and returns nothing.
    QCOMPARE(usb.read(100), std::string());
    QVERIFY(!errorOf([] { UsbTransport(0x1234, 0x5678).open(); }).isEmpty());
  }

  void controllerOverUsb() {
    LedController c(usbOptions(400, 5));
    c.open("usb");
    QCOMPARE(c.identity().at("proto"), std::string("1"));
    c.definePreset(1, {{"W57", 0.5}});
    c.recallPreset(1);
    QCOMPARE(c.status().levels[2], 32768u);
    QVERIFY(!errorOf([&] { c.request("FLY"); }).isEmpty());
    // A sequence's events arrive over the bulk IN endpoint.
    c.defineSequence({"1:settle=5:fire=7:hold=120"});
    c.run();
    QVERIFY(c.waitForEvent("DONE", 3000).has_value());
    int xsync = 0;
    for (const Message& m : c.takeEvents()) xsync += m.name == "XSYNC";
    QCOMPARE(xsync, 3);
    QVERIFY(device_.outTransfers > 0);
  }

  void unplugAndReplugReconnects() {
    LedController c(usbOptions(300, 6));
    int left = 0, arrived = 0;
    connect(&c, &LedController::usbHotplug, this, [&](bool in) { (in ? arrived : left)++; });
    c.open("usb");
    c.definePreset(2, {{"Red", 0.25}});
    unplug();
    std::thread replug([this] {
      std::this_thread::sleep_for(std::chrono::milliseconds(150));
      {
        std::lock_guard lock(device_.mutex);
        device_.firmware = LedFirmware();  // the device lost power: it restarts empty
        device_.input.clear();
        device_.output.clear();
      }
      plugIn();
    });
    const QString error = errorOf([&] {
      for (int i = 0; i < 5; ++i) c.status();
    });
    replug.join();
    QVERIFY2(error.isEmpty(), qPrintable(error));
    QVERIFY(c.reconnects() >= 1);
    // The controller restored its preset on the restarted device.
    QCOMPARE(c.request("PRESET GET 2").fields.at("Red"), std::string("16384"));
    QCoreApplication::processEvents();  // the queued hotplug signals
    QVERIFY(left >= 1);
    QVERIFY(arrived >= 1);
  }
};

QTEST_GUILESS_MAIN(TestLedUsb)
#include "test_led_usb.moc"
