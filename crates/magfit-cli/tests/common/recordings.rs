//! The recordings under tests/data/real that the byte-for-byte and the tolerance tests
//! hold, each read with the columns the defaults choose (none needs --columns).

pub const RECORDINGS: &[&str] = &[
    "bazhin_mag_out/mag_out.txt",
    "broad_30_stationary_magnet_C/mag.csv",
    "broad_32_attached_magnet_1cm/mag.csv",
    "caribou_timspi/imu_gnss_data.csv",
    "ck_explorer_accmag/acc_mag_log.csv",
    "hamagure_set1/data-set_1.csv",
    "hamagure_set2/data-set_2.csv",
    "qmc5883l_tomisuarez/noisy_raw_data.csv",
    "wagonwheel_example/data.csv",
];
