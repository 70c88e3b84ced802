//! Payloads behind a valid header: the golden files' headers with the payload length and the
//! CRC made to fit the fuzzer's bytes, so every input reaches the payload decoder: both ProMP
//! files (version 1, and version 2 with stored log-determinants) and the vector file.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mlcur_core::{Mixture, ProMpModel, Rule};

const PROMP: &[u8] = include_bytes!("../../../models/golden-promp-f32.mlcur");
const VECTOR: &[u8] = include_bytes!("../../../models/golden-vector-f64.mlcur");
const LOG_DET: &[u8] = include_bytes!("../../../models/golden-promp-f32-log-det.mlcur");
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
    let mut promp = Box::new(ProMpModel::<f32, 3, 2, 3, 2, 4, 8, 0>::zeroed());
    let _ = promp.decode_into(&framed(PROMP, data));
    if promp.decode_into(&framed(LOG_DET, data)).is_ok() {
        let _ = promp.mixture().choose(&[0.5, -0.5], Rule::HighestPeak);
    }
    let mut vector = Box::new(Mixture::<f64, 2, 3, 4, 5, 5>::zeroed());
    let _ = vector.decode_into(&framed(VECTOR, data));
});
