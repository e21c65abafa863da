//! `Values`: the current estimate of every variable, sorted by key.

use std::collections::BTreeMap;

use super::{Key, TypedKey, Value, Variable};

/// Variables by key, in key order (BTreeMap: deterministic iteration).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Values {
    map: BTreeMap<Key, Value>,
}

impl Values {
    pub fn new() -> Self {
        Self::default()
    }

    /// Inserts or replaces; returns the previous value.
    pub fn insert<V: Variable>(&mut self, key: TypedKey<V>, value: V) -> Option<Value> {
        self.map.insert(key.key(), value.into_value())
    }

    /// Inserts an untyped value (used by file readers, which check types themselves).
    pub fn insert_value(&mut self, key: Key, value: Value) -> Option<Value> {
        self.map.insert(key, value)
    }

    pub fn get<V: Variable>(&self, key: TypedKey<V>) -> Option<&V> {
        self.map.get(&key.key()).and_then(V::from_value)
    }

    pub fn value(&self, key: Key) -> Option<&Value> {
        self.map.get(&key)
    }

    pub fn value_mut(&mut self, key: Key) -> Option<&mut Value> {
        self.map.get_mut(&key)
    }

    pub fn contains(&self, key: Key) -> bool {
        self.map.contains_key(&key)
    }

    pub fn len(&self) -> usize {
        self.map.len()
    }

    pub fn is_empty(&self) -> bool {
        self.map.is_empty()
    }

    pub fn keys(&self) -> impl Iterator<Item = Key> + '_ {
        self.map.keys().copied()
    }

    pub fn iter(&self) -> impl Iterator<Item = (Key, &Value)> + '_ {
        self.map.iter().map(|(k, v)| (*k, v))
    }
}
