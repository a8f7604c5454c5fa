//! Choosing a Liberty on USB, and the port specs every caller opens with
//! (FORMATS.md, "Device discovery"): what `usb` and `usb:BUS:ADDR` mean with
//! zero, one or several units, a unit waiting for its firmware, and RS-232's bauds.
#![allow(clippy::unwrap_used)]

use phalanx_liberty::driver::Link;
use phalanx_liberty::port::{self, PortError, PortSpec};
use phalanx_liberty::usb::{self, UnitState, UsbAddress, UsbError, UsbUnit};

fn unit(bus: &str, address: u8, product_id: u16) -> UsbUnit {
    UsbUnit {
        at: UsbAddress {
            bus: bus.to_owned(),
            address,
        },
        product_id,
        product: None,
        serial: None,
    }
}

fn at(bus: &str, address: u8) -> UsbAddress {
    UsbAddress {
        bus: bus.to_owned(),
        address,
    }
}

#[test]
fn port_specs_name_usb_units_or_paths() {
    assert_eq!(PortSpec::parse("usb").unwrap(), PortSpec::Usb(None));
    assert_eq!(PortSpec::parse("USB").unwrap(), PortSpec::Usb(None));
    assert_eq!(
        PortSpec::parse("usb:1:14").unwrap(),
        PortSpec::Usb(Some(at("1", 14)))
    );
    // lsusb's zero-padded form names the same unit.
    let PortSpec::Usb(Some(padded)) = PortSpec::parse("usb:001:014").unwrap() else {
        panic!()
    };
    assert_eq!(padded.address, 14);
    let units = [unit("1", 14, usb::PRODUCT_READY)];
    assert_eq!(usb::select(&units, Some(&padded)).unwrap().at, at("1", 14));
    assert_eq!(
        PortSpec::parse("/dev/pts/3").unwrap(),
        PortSpec::Path("/dev/pts/3".into())
    );
    assert_eq!(
        PortSpec::parse("usbserial").unwrap(),
        PortSpec::Path("usbserial".into())
    );
    for bad in [
        "",
        "usb:",
        "usb:1",
        "usb:1:",
        "usb::4",
        "usb:1:300",
        "usb:1:0",
        "usb:1:x",
    ] {
        let err = PortSpec::parse(bad).unwrap_err();
        assert!(matches!(err, PortError::Spec { .. }), "{bad:?}: {err}");
        assert!(err.to_string().contains("usb:BUS:ADDR"), "{err}");
    }
    assert_eq!(PortSpec::parse("usb:2:7").unwrap().to_string(), "usb:2:7");
}

#[test]
fn usb_chooses_the_only_liberty_and_ignores_other_polhemus_devices() {
    let units = [
        unit("1", 3, 0xEF20), // a Patriot
        unit("1", 14, usb::PRODUCT_READY),
    ];
    let chosen = usb::select(&units, None).unwrap();
    assert_eq!(chosen.at, at("1", 14));
    assert_eq!(chosen.spec(), "usb:1:14");
    assert_eq!(chosen.state(), UnitState::Ready);
}

#[test]
fn usb_with_no_unit_says_so_and_lists_what_was_found() {
    let err = usb::select(&[], None).unwrap_err();
    assert!(matches!(err, UsbError::NoUnit { .. }));
    let text = err.to_string();
    assert!(
        text.contains("no Liberty on USB") && text.contains("no Polhemus device"),
        "{text}"
    );

    let other = [unit("2", 5, 0x0002)];
    let text = usb::select(&other, None).unwrap_err().to_string();
    assert!(
        text.contains("usb:2:5") && text.contains("not a Liberty v2"),
        "{text}"
    );
}

#[test]
fn usb_with_several_units_asks_which_listing_them() {
    let units = [
        unit("1", 14, usb::PRODUCT_READY),
        unit("3", 2, usb::PRODUCT_READY),
        unit("3", 9, usb::PRODUCT_NEEDS_FIRMWARE),
    ];
    let err = usb::select(&units, None).unwrap_err();
    let UsbError::SeveralUnits { found } = &err else {
        panic!("{err}")
    };
    assert_eq!(found.len(), 3);
    let text = err.to_string();
    for spec in ["usb:1:14", "usb:3:2", "usb:3:9", "usb:BUS:ADDR"] {
        assert!(text.contains(spec), "{spec} in {text}");
    }
    assert!(text.contains("waiting for its firmware"), "{text}");
    // Naming one chooses it.
    assert_eq!(
        usb::select(&units, Some(&at("3", 2))).unwrap().at,
        at("3", 2)
    );
}

#[test]
fn an_address_with_nothing_there_lists_what_is() {
    let units = [unit("1", 14, usb::PRODUCT_READY)];
    let err = usb::select(&units, Some(&at("1", 15))).unwrap_err();
    assert!(matches!(err, UsbError::NotFound { .. }));
    let text = err.to_string();
    assert!(
        text.contains("USB 1:15") && text.contains("usb:1:14"),
        "{text}"
    );
}

#[test]
fn a_unit_without_firmware_says_how_to_load_it() {
    for choice in [None, Some(at("1", 9))] {
        let units = [unit("1", 9, usb::PRODUCT_NEEDS_FIRMWARE)];
        let err = usb::select(&units, choice.as_ref()).unwrap_err();
        assert!(matches!(err, UsbError::NeedsFirmware { .. }), "{err}");
        let text = err.to_string();
        for part in [
            "0f44:ff21",
            "no firmware",
            "fxload -t fx2 -D /dev/bus/usb/001/009",
            "LbtyUsbHS.hex",
            "a3load.hex",
            "udev",
            "0f44:ff20",
        ] {
            assert!(text.contains(part), "{part:?} in {text}");
        }
    }
}

#[test]
fn denied_permission_says_which_udev_rule_lets_the_user_in() {
    let text = UsbError::PermissionDenied { at: at("1", 14) }.to_string();
    for part in [
        "/dev/bus/usb/001/014",
        "/etc/udev/rules.d/",
        "ATTR{idVendor}==\"0f44\"",
        "ATTR{idProduct}==\"ff20\"",
        "udevadm control --reload-rules",
    ] {
        assert!(text.contains(part), "{part:?} in {text}");
    }
}

#[test]
fn a_missing_endpoint_is_named() {
    let text = UsbError::NoEndpoints {
        at: at("1", 14),
        found: "interface 0 alt 0: Bulk 0x02".into(),
    }
    .to_string();
    assert!(
        text.contains("0x04") && text.contains("0x88") && text.contains("Bulk 0x02"),
        "{text}"
    );
}

#[test]
fn rs232_runs_at_the_manuals_three_bauds_only() {
    for baud in port::RS232_BAUDS {
        assert_eq!(port::check_rs232_baud(baud).unwrap(), baud);
    }
    assert_eq!(port::DEFAULT_RS232_BAUD, 115_200);
    for baud in [0, 9_600, 19_200, 38_401, 230_400, 921_600] {
        let err = port::open("/dev/ttyS0", Link::Rs232 { baud })
            .map(|_| ())
            .unwrap_err();
        assert!(matches!(err, PortError::Baud { .. }), "{baud}: {err}");
        let text = err.to_string();
        assert!(text.contains("38400, 57600 or 115200"), "{text}");
        assert!(text.contains("no handshake"), "{text}");
    }
}

#[test]
fn usb_is_not_an_rs232_link() {
    let err = port::open("usb", Link::Rs232 { baud: 115_200 })
        .map(|_| ())
        .unwrap_err();
    assert!(matches!(err, PortError::UsbIsNotRs232 { .. }), "{err}");
}

#[test]
fn a_pseudo_terminal_opens_as_a_usb_link_and_as_rs232() {
    use phalanx_liberty::transport::{SerialTransport, Transport};
    use std::time::Duration;
    let (mut controller, device) = SerialTransport::pty_pair().unwrap();
    let path = device.name();
    for link in [Link::Usb, Link::Rs232 { baud: 57_600 }] {
        let mut t = port::open(&path, link).unwrap();
        t.write_all(b"P").unwrap();
        let mut buf = [0u8; 4];
        let n = controller
            .read(&mut buf, Duration::from_millis(500))
            .unwrap();
        assert_eq!(&buf[..n], b"P");
    }
}

#[test]
fn a_missing_path_is_an_error_naming_it() {
    let err = port::open("/nonexistent/ttyLIB0", Link::Usb)
        .map(|_| ())
        .unwrap_err();
    assert!(err.to_string().contains("/nonexistent/ttyLIB0"), "{err}");
}

#[test]
fn the_listing_of_a_unit_gives_the_spec_to_open_it_with() {
    let ready = port::usb_entry(&unit("1", 14, usb::PRODUCT_READY));
    assert_eq!(ready.spec, "usb:1:14");
    assert!(ready.usable);
    assert!(ready.to_string().starts_with("usb:1:14\t"), "{ready}");
    assert!(ready.description.contains("0f44:ff20") && ready.description.contains("ready"));
    let waiting = port::usb_entry(&unit("1", 9, usb::PRODUCT_NEEDS_FIRMWARE));
    assert!(!waiting.usable);
    assert!(
        waiting.description.contains("waiting for its firmware")
            && waiting.description.contains("fxload")
    );
}
