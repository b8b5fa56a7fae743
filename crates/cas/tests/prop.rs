//! Property tests of the blob store.

use cas::Store;
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Any byte string round-trips through `put`/`get` and through the streaming API, and its
    /// digest is exactly `blake3::hash` of the bytes.
    #[test]
    fn any_bytes_round_trip_and_digest_is_blake3(
        data in prop::collection::vec(any::<u8>(), 0..70_000),
        start_frac in 0.0f64..=1.0,
    ) {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path()).unwrap();
        let d = store.put(&data).unwrap();
        prop_assert_eq!(*d.as_bytes(), *blake3::hash(&data).as_bytes());
        prop_assert_eq!(store.get(&d).unwrap(), data.clone());
        prop_assert_eq!(store.put_reader(&data[..]).unwrap(), d);
        let mut back = Vec::new();
        std::io::Read::read_to_end(&mut store.reader(&d).unwrap(), &mut back).unwrap();
        prop_assert_eq!(&back, &data);
        let start = (start_frac * data.len() as f64) as u64;
        let len = (data.len() as u64 - start).min(1000);
        let range = store.get_range(&d, start, len).unwrap();
        prop_assert_eq!(&range[..], &data[start as usize..(start + len) as usize]);
    }

    /// Parsing the text form of any digest gives the digest back.
    #[test]
    fn digest_text_round_trips(bytes in any::<[u8; 32]>()) {
        let d = cas::Digest::from_bytes(bytes);
        prop_assert_eq!(d.to_string().parse::<cas::Digest>().unwrap(), d);
        prop_assert_eq!(d.to_string(), blake3::Hash::from_bytes(bytes).to_hex().to_string());
    }
}
