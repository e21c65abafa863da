//! Typed variable keys.
//!
//! A key is a one-letter symbol and an index, packed in a `u64` (letter in the top
//! byte), printed the same everywhere: `x12` is keyframe pose 12, `s305` stalk 305.
//! Containers store the plain [`Key`]; the API takes a [`TypedKey<V>`], so inserting
//! a value of the wrong type does not compile (factrs' typed symbols).

use std::fmt;
use std::marker::PhantomData;

/// A variable's identity: symbol letter and index packed into 64 bits.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Key(pub u64);

const INDEX_BITS: u32 = 56;
const INDEX_MASK: u64 = (1 << INDEX_BITS) - 1;
/// The largest index a key can hold (2^56 − 1); larger ones would alias.
pub const MAX_INDEX: u64 = INDEX_MASK;

impl Key {
    /// Key for `letter` (an ASCII letter) and `index` (< 2^56).
    pub const fn new(letter: char, index: u64) -> Self {
        Key(((letter as u64) << INDEX_BITS) | (index & INDEX_MASK))
    }
    pub const fn letter(self) -> char {
        (self.0 >> INDEX_BITS) as u8 as char
    }
    pub const fn index(self) -> u64 {
        self.0 & INDEX_MASK
    }

    /// Parses the printed form (`x12`): one ASCII letter and a decimal index.
    pub fn parse(text: &str) -> Option<Key> {
        let mut chars = text.chars();
        let letter = chars.next().filter(|c| c.is_ascii_alphabetic())?;
        let digits = chars.as_str();
        if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        let index: u64 = digits.parse().ok().filter(|i| *i <= MAX_INDEX)?;
        Some(Key::new(letter, index))
    }
}

impl fmt::Display for Key {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}{}", self.letter(), self.index())
    }
}

impl fmt::Debug for Key {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(self, f)
    }
}

/// A key that also names the type of the variable it refers to.
///
/// ```
/// use rowslam::graph::key::{S, X};
/// use rowslam::graph::{Point3, Values, SE3};
///
/// let mut values = Values::new();
/// values.insert(X(12), SE3::identity());
/// values.insert(S(305), Point3::new(1.0, 0.38, 0.0));
/// assert_eq!(X(12).to_string(), "x12");
/// assert!(values.get(S(305)).is_some());
/// // values.insert(S(1), SE3::identity()); // does not compile: s keys hold points
/// ```
pub struct TypedKey<V> {
    key: Key,
    _type: PhantomData<fn() -> V>,
}

impl<V> TypedKey<V> {
    pub const fn new(letter: char, index: u64) -> Self {
        TypedKey {
            key: Key::new(letter, index),
            _type: PhantomData,
        }
    }

    /// Asserts that `key` holds a `V`: for keys read from files, whose types the
    /// factor checks again when it evaluates.
    pub const fn from_key(key: Key) -> Self {
        TypedKey {
            key,
            _type: PhantomData,
        }
    }
    pub const fn key(&self) -> Key {
        self.key
    }
}

impl<V> Clone for TypedKey<V> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<V> Copy for TypedKey<V> {}

impl<V> fmt::Display for TypedKey<V> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(&self.key, f)
    }
}
impl<V> fmt::Debug for TypedKey<V> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(&self.key, f)
    }
}

impl<V> From<TypedKey<V>> for Key {
    fn from(k: TypedKey<V>) -> Key {
        k.key
    }
}

use super::{Plane3, Point3, Unit3, SE2, SE3};

/// Keyframe body pose `x_i` in SE(3).
#[allow(non_snake_case)]
pub const fn X(i: u64) -> TypedKey<SE3> {
    TypedKey::new('x', i)
}
/// Planar pose `x_i` in SE(2) (2-D pose graphs).
pub const fn x2(i: u64) -> TypedKey<SE2> {
    TypedKey::new('x', i)
}
/// The ground plane `g_i` (one per segment; `G(0)` when there is one).
#[allow(non_snake_case)]
pub const fn G(i: u64) -> TypedKey<Plane3> {
    TypedKey::new('g', i)
}
/// A corn plane `p_i` (one per row side and segment).
#[allow(non_snake_case)]
pub const fn P(i: u64) -> TypedKey<Plane3> {
    TypedKey::new('p', i)
}
/// Stalk `s_j`: the point where its axis meets the ground.
#[allow(non_snake_case)]
pub const fn S(i: u64) -> TypedKey<Point3> {
    TypedKey::new('s', i)
}
/// Camera extrinsic `e_i` (body_from_camera).
#[allow(non_snake_case)]
pub const fn E(i: u64) -> TypedKey<SE3> {
    TypedKey::new('e', i)
}
/// A unit direction `u_i`.
#[allow(non_snake_case)]
pub const fn U(i: u64) -> TypedKey<Unit3> {
    TypedKey::new('u', i)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_print_as_letter_and_index_and_sort_by_letter_then_index() {
        assert_eq!(S(305).to_string(), "s305");
        assert_eq!(X(12).key().index(), 12);
        assert_eq!(X(12).key().letter(), 'x');
        assert!(Key::new('g', 999) < Key::new('s', 0));
        assert!(X(2).key() < X(10).key());
        assert_eq!(Key::parse("s305"), Some(S(305).key()));
        for bad in ["", "s", "305", "s-1", "s1x", "ß3", "s99999999999999999999"] {
            assert_eq!(Key::parse(bad), None, "{bad}");
        }
    }
}
