// The camera rig's USB path: one emulated Canon EOS 800D (04a9:32c9) behind usbdevfs in a
// umockdev testbed, driven by the unmodified libgphoto2 USB stack (usb1 iolib → libusb). The
// device side speaks USB-PTP containers to the same EmulatedCamera the PTP/IP emulator serves.
// Run under umockdev-wrapper (CTest does).
#include <linux/usb/ch9.h>
#include <linux/usbdevice_fs.h>
#include <sys/ioctl.h>
#include <umockdev.h>

#include <QTemporaryDir>
#include <QTest>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <mutex>

#include "core/io/image_io.h"
#include "core/util/sha256.h"
#include "hardware/camera/camera_rig.h"
#include "hardware/camera/emulator_rig.h"
#include "hardware/camera/ptp.h"

using namespace skin;
using namespace skin::camera;

namespace {

constexpr const char* kSysfs = "/sys/devices/pci0000:00/0000:00:14.0/usb1/1-3";
constexpr const char* kDevice = "/dev/bus/usb/001/005";
constexpr unsigned char kBulkIn = 0x81, kBulkOut = 0x02, kInterruptIn = 0x83;

// USB-PTP (PIMA 15740 USB still image class): containers [u32 length][u16 type][u16 code][u32
// transaction][payload]; type 1 command, 2 data, 3 response, 4 event (interrupt pipe).
std::string container(std::uint16_t type, std::uint16_t code, std::uint32_t tid,
                      std::string_view payload) {
  ptp::Writer w;
  w.u32(static_cast<std::uint32_t>(12 + payload.size())).u16(type).u16(code).u32(tid);
  w.bytes(payload);
  return w.take();
}

struct UsbCamera {
  std::mutex mutex;
  EmulatedCamera* camera = nullptr;
  std::string rx;  // host → device bytes not yet a whole container
  std::optional<EmulatedCamera::Operation> waitingForData;  // a command whose data follows
  std::deque<std::string> toHost;                           // containers for the bulk IN endpoint
  std::deque<std::string> events;                           // containers for the interrupt endpoint
  std::size_t toHostOffset = 0;
  std::deque<UMockdevIoctlData*> pendingBulk, pendingInterrupt, done;
  int operations = 0;
  std::string devnode = kDevice;  // where the camera is now; other nodes were unplugged

  // The device lost power: nothing in flight survives.
  void reset() {
    rx.clear();
    waitingForData.reset();
    toHost.clear();
    events.clear();
    toHostOffset = 0;
    for (auto* queue : {&pendingBulk, &pendingInterrupt, &done}) {
      for (UMockdevIoctlData* d : *queue) umockdev_ioctl_data_unref(d);
      queue->clear();
    }
  }

  void answer(const EmulatedCamera::Operation& op) {
    ++operations;
    const EmulatedCamera::Reply r = camera->handle(op);
    if (r.dataOut) toHost.push_back(container(2, op.code, op.transaction, *r.dataOut));
    ptp::Writer params;
    for (auto p : r.params) params.u32(p);
    toHost.push_back(container(3, r.code, op.transaction, params.data()));
  }
  void consume() {
    while (rx.size() >= 12) {
      ptp::Reader h(rx, "USB-PTP container");
      const std::uint32_t length = h.u32();
      const std::uint16_t type = h.u16(), code = h.u16();
      const std::uint32_t tid = h.u32();
      if (length < 12) {  // not a container: drop what came
        rx.clear();
        return;
      }
      if (rx.size() < length) return;
      const std::string payload = rx.substr(12, length - 12);
      rx.erase(0, length);
      if (type == 1) {
        EmulatedCamera::Operation op;
        op.code = code;
        op.transaction = tid;
        ptp::Reader p(payload, "command parameters");
        while (p.remaining() >= 4) op.params.push_back(p.u32());
        // Operations with a host → device data phase (the only two libgphoto2 sends here).
        if (code == ptp::SetDevicePropValue || code == ptp::EosSetDevicePropValueEx)
          waitingForData = op;
        else
          answer(op);
      } else if (type == 2 && waitingForData) {
        waitingForData->dataIn = payload;
        answer(*waitingForData);
        waitingForData.reset();
      }
    }
  }
  void pump() {
    for (const auto& e : camera->takeEvents()) {
      ptp::Writer params;
      for (auto p : e.params) params.u32(p);
      events.push_back(container(4, e.code, e.transaction, params.data()));
    }
    while (!pendingInterrupt.empty() && !events.empty()) {
      complete(pendingInterrupt, events.front());
      events.pop_front();
    }
    while (!pendingBulk.empty() && !toHost.empty()) {
      const std::string& c = toHost.front();
      UMockdevIoctlData* urbData = pendingBulk.front();
      auto* urb = reinterpret_cast<usbdevfs_urb*>(urbData->data);
      const std::size_t n =
          std::min(c.size() - toHostOffset, static_cast<std::size_t>(urb->buffer_length));
      UMockdevIoctlData* buffer = umockdev_ioctl_data_resolve(
          urbData, G_STRUCT_OFFSET(usbdevfs_urb, buffer), urb->buffer_length, nullptr);
      std::memcpy(buffer->data, c.data() + toHostOffset, n);
      umockdev_ioctl_data_unref(buffer);
      toHostOffset += n;
      if (toHostOffset == c.size()) {
        toHost.pop_front();
        toHostOffset = 0;
      }
      urb->actual_length = static_cast<int>(n);
      urb->status = 0;
      pendingBulk.pop_front();
      done.push_back(urbData);
    }
  }
  // One interrupt URB takes one whole event container.
  void complete(std::deque<UMockdevIoctlData*>& queue, const std::string& bytes) {
    UMockdevIoctlData* urbData = queue.front();
    queue.pop_front();
    auto* urb = reinterpret_cast<usbdevfs_urb*>(urbData->data);
    const std::size_t n = std::min(bytes.size(), static_cast<std::size_t>(urb->buffer_length));
    UMockdevIoctlData* buffer = umockdev_ioctl_data_resolve(
        urbData, G_STRUCT_OFFSET(usbdevfs_urb, buffer), urb->buffer_length, nullptr);
    std::memcpy(buffer->data, bytes.data(), n);
    umockdev_ioctl_data_unref(buffer);
    urb->actual_length = static_cast<int>(n);
    urb->status = 0;
    done.push_back(urbData);
  }
  // Control transfers: string descriptors and the PTP class's GET_DEVICE_STATUS.
  int control(unsigned char* setupAndData) {
    const auto* s = reinterpret_cast<const usb_ctrlrequest*>(setupAndData);
    unsigned char* out = setupAndData + 8;
    int n = 0;
    if (s->bRequest == USB_REQ_GET_DESCRIPTOR && (s->wValue >> 8) == USB_DT_STRING) {
      static const char* strings[] = {nullptr, "Canon Inc.", "Canon Digital Camera", "EMU800D0001"};
      const int index = s->wValue & 0xff;
      if (index == 0) {
        const unsigned char english[] = {4, 3, 0x09, 0x04};
        std::memcpy(out, english, 4);
        n = 4;
      } else if (index < 4) {
        const std::size_t len = std::strlen(strings[index]);
        n = static_cast<int>(2 + 2 * len);
        out[0] = static_cast<unsigned char>(n);
        out[1] = 3;
        for (std::size_t i = 0; i < len; ++i) {
          out[2 + 2 * i] = static_cast<unsigned char>(strings[index][i]);
          out[3 + 2 * i] = 0;
        }
      }
      n = std::min<int>(n, s->wLength);
    } else if (s->bRequestType == 0xA1 && s->bRequest == 0x67) {
      const unsigned char ok[] = {4, 0, 0x01, 0x20};  // length 4, code 0x2001
      std::memcpy(out, ok, 4);
      n = 4;
    }
    return n;
  }
};

gboolean onIoctl(UMockdevIoctlBase*, UMockdevIoctlClient* client, gpointer self) {
  auto& dev = *static_cast<UsbCamera*>(self);
  const gulong request = umockdev_ioctl_client_get_request(client);
  UMockdevIoctlData* arg = umockdev_ioctl_client_get_arg(client);
  std::lock_guard lock(dev.mutex);
  if (dev.devnode != umockdev_ioctl_client_get_devnode(client)) {  // a handle from before a replug
    umockdev_ioctl_client_complete(client, -1, ENODEV);
    return TRUE;
  }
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
    case USBDEVFS_GETDRIVER:
    case USBDEVFS_IOCTL:  // no kernel driver bound
      umockdev_ioctl_client_complete(client, -1, ENODATA);
      return TRUE;
    case USBDEVFS_CLAIMINTERFACE:
    case USBDEVFS_RELEASEINTERFACE:
    case USBDEVFS_SETINTERFACE:
    case USBDEVFS_SETCONFIGURATION:
    case USBDEVFS_CLEAR_HALT:
    case USBDEVFS_RESET:
    case USBDEVFS_RESETEP:
      umockdev_ioctl_client_complete(client, 0, 0);
      return TRUE;
    case USBDEVFS_SUBMITURB: {
      UMockdevIoctlData* urbData =
          umockdev_ioctl_data_resolve(arg, 0, sizeof(usbdevfs_urb), nullptr);
      auto* urb = reinterpret_cast<usbdevfs_urb*>(urbData->data);
      UMockdevIoctlData* buffer = umockdev_ioctl_data_resolve(
          urbData, G_STRUCT_OFFSET(usbdevfs_urb, buffer), urb->buffer_length, nullptr);
      if (urb->type == USBDEVFS_URB_TYPE_CONTROL) {
        urb->actual_length = dev.control(buffer->data);
        urb->status = 0;
        dev.done.push_back(urbData);
      } else if (urb->endpoint == kBulkOut) {
        dev.rx.append(reinterpret_cast<const char*>(buffer->data),
                      static_cast<std::size_t>(urb->buffer_length));
        dev.consume();
        urb->actual_length = urb->buffer_length;
        urb->status = 0;
        dev.done.push_back(urbData);
      } else if (urb->endpoint == kBulkIn) {
        dev.pendingBulk.push_back(urbData);
      } else if (urb->endpoint == kInterruptIn) {
        dev.pendingInterrupt.push_back(urbData);
      } else {
        umockdev_ioctl_data_unref(buffer);
        umockdev_ioctl_data_unref(urbData);
        umockdev_ioctl_client_complete(client, -1, EINVAL);
        return TRUE;
      }
      umockdev_ioctl_data_unref(buffer);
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
    case USBDEVFS_DISCARDURB: {
      const gulong address = reinterpret_cast<gulong>(*reinterpret_cast<void**>(arg->data));
      for (auto* queue : {&dev.pendingBulk, &dev.pendingInterrupt})
        for (auto it = queue->begin(); it != queue->end(); ++it)
          if ((*it)->client_addr == address) {
            reinterpret_cast<usbdevfs_urb*>((*it)->data)->status = -ENOENT;
            dev.done.push_back(*it);
            queue->erase(it);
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

std::string deviceDescription() {
  gchar* text = nullptr;
  GError* error = nullptr;
  const std::string file = SKIN_SOURCE_DIR "/tests/data/eos800d.umockdev";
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

class TestCameraUsb : public QObject {
  Q_OBJECT

  QTemporaryDir home_;
  UMockdevTestbed* testbed_ = nullptr;
  UMockdevIoctlBase* handler_ = nullptr;
  std::unique_ptr<EmulatorScene> scene_;
  std::unique_ptr<EmulatedCamera> camera_;
  UsbCamera device_;

 private slots:
  void initTestCase() {
    const char* preload = std::getenv("LD_PRELOAD");
    if (!preload || !std::strstr(preload, "umockdev-preload"))
      QSKIP("run under umockdev-wrapper (CTest does)");
    qputenv("HOME", home_.path().toUtf8());
    Scene scene = defaultEmulatorScene();
    scene.subject.width = 180;
    scene.subject.height = 120;
    scene.renderLutBins = {16, 4, 16, 2};
    scene_ = std::make_unique<EmulatorScene>(scene, 1);
    EmulatedCameraSpec spec;
    spec.serial = "EMU800D0001";
    spec.canon = true;
    LightWeights light{};
    light[2] = 0.9;  // W57
    camera_ = std::make_unique<EmulatedCamera>(spec, scene_->renderer(), [light] { return light; });
    device_.camera = camera_.get();
    testbed_ = umockdev_testbed_new();
    handler_ = umockdev_ioctl_base_new();
    g_signal_connect(handler_, "handle-ioctl", G_CALLBACK(onIoctl), &device_);
    GError* error = nullptr;
    const std::string description = deviceDescription();
    QVERIFY2(umockdev_testbed_attach_ioctl(testbed_, kDevice, handler_, &error) &&
                 umockdev_testbed_add_from_string(testbed_, description.c_str(), &error),
             error ? error->message : "?");
  }

  void detectConfigureCaptureDownload() {
    const std::vector<CameraInfo> found = detectCameras({});
    QCOMPARE(found.size(), std::size_t(1));
    QCOMPARE(found[0].model, std::string("Canon EOS 800D"));
    QCOMPARE(found[0].port, std::string("usb:001,005"));
    CameraRig rig;
    rig.open(found);
    QCOMPARE(rig.cameras()[0].serial, std::string("EMU800D0001"));
    QCOMPARE(rig.cameras()[0].product, std::string("Canon EOS 800D"));
    const auto checks = rig.configure({{"iso", "200"}});
    QVERIFY2(checks[0].ok(), (checks[0].readBack + checks[0].error).c_str());
    QTemporaryDir out;
    const CaptureReport r = rig.capture(out.path().toStdString(), {});
    QVERIFY2(r.complete(), r.toJson().dump().c_str());
    const DownloadedFile& f = r.cameras[0].files.at(0);
    QCOMPARE(sha256File(f.path), f.sha256);
    QCOMPARE(readImage(f.path).width, 160);
    QCOMPARE(rig.liveView(0, 1, 0, out.path().toStdString()).size(), std::size_t(1));
    QVERIFY(device_.operations > 10);
  }

  // Unplugged and plugged into another port, the camera comes back at a new bus address
  // (usb:001,006): the rig finds it again by its serial number.
  void replugAtNewAddress() {
    CameraRig rig;
    rig.open(detectCameras({}));
    QCOMPARE(rig.cameras()[0].port, std::string("usb:001,005"));
    umockdev_testbed_uevent(testbed_, kSysfs, "remove");
    umockdev_testbed_remove_device(testbed_, kSysfs);
    umockdev_testbed_detach_ioctl(testbed_, kDevice, nullptr);
    {
      std::lock_guard lock(device_.mutex);
      device_.reset();
      device_.devnode = "/dev/bus/usb/001/006";
    }
    camera_->resetSession();
    // The camera and its interface on port 4 at device number 6.
    std::string description = deviceDescription();
    description =
        description.substr(0, description.find("\n\nP: /devices/pci0000:00/0000:00:14.0/usb1\n"));
    for (const auto& [from, to] :
         std::vector<std::pair<std::string, std::string>>{{"usb1/1-3", "usb1/1-4"},
                                                          {"1-3:1.0", "1-4:1.0"},
                                                          {"bus/usb/001/005", "bus/usb/001/006"},
                                                          {"DEVNUM=005", "DEVNUM=006"},
                                                          {"devnum=5", "devnum=6"},
                                                          {"devpath=3", "devpath=4"},
                                                          {"MINOR=4", "MINOR=5"}})
      for (std::size_t at; (at = description.find(from)) != std::string::npos;)
        description.replace(at, from.size(), to);
    GError* error = nullptr;
    QVERIFY2(umockdev_testbed_attach_ioctl(testbed_, "/dev/bus/usb/001/006", handler_, &error) &&
                 umockdev_testbed_add_from_string(testbed_, description.c_str(), &error),
             error ? error->message : "?");
    umockdev_testbed_uevent(testbed_, "/sys/devices/pci0000:00/0000:00:14.0/usb1/1-4", "add");
    QTemporaryDir out;
    CaptureOptions o;
    o.prefix = "a-";
    CaptureReport r = rig.capture(out.path().toStdString(), o);
    if (!r.complete()) {  // the failure queued the reconnect; the next capture finds the camera
      o.prefix = "b-";
      r = rig.capture(out.path().toStdString(), o);
    }
    QVERIFY2(r.complete(), r.toJson().dump().c_str());
    QCOMPARE(rig.health()[0].port, std::string("usb:001,006"));
    QVERIFY(rig.health()[0].reconnects >= 1);
  }
};

QTEST_GUILESS_MAIN(TestCameraUsb)
#include "test_camera_usb.moc"
