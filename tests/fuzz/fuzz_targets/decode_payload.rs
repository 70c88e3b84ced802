//! Payloads behind a valid header: the golden files' headers with the payload length and the
//! CRC made to fit the fuzzer's bytes, so every input reaches the payload decoder: both ProMP
//! files (version 1, and version 2 with stored log-determinants) and the vector file. The
//! properties of `decode_model` are asserted on each.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mlcur_fuzz::{GOLDEN_LOG_DET, GOLDEN_PROMP, GOLDEN_VECTOR, check_decoders};

const HEADER: usize = 44;
const CRC: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

fn framed(header: &[u8], payload: &[u8]) -> Vec<u8> {
    let mut file = header[..HEADER].to_vec();
    file[40..44].copy_from_slice(&(payload.len() as u32).to_le_bytes());
    file.extend_from_slice(payload);
    let crc = CRC.checksum(&file);
    file.extend_from_slice(&crc.to_le_bytes());
    file
}

fuzz_target!(|data: &[u8]| {
    for header in [GOLDEN_PROMP, GOLDEN_LOG_DET, GOLDEN_VECTOR] {
        check_decoders(&framed(header, data));
    }
});
